"""How long one Bhattacharyya overlap takes at the book's sizes, and how its counting splits.

For each video of the last ``make book`` (``_build/results/NAME/trajectories.npz``), every
generated trajectory is scored against the training trajectory (positions and speeds, the
reference's grid built once, as a per-video run does): printed, the best of ``--repeat`` times
per overlap, and of that the share spent binning the generated points (``compare._codes``).

    OPENBLAS_NUM_THREADS=1 python bench/overlap_speed.py [--videos no dialog stress cap12_edit] [--repeat 3]
"""

import numpy as np

from _built_runs import arguments, best_of, runs
from replicate import compare
from replicate.archives import RUN_TRAJECTORIES, load_trajectory


def main():
    args = arguments(__doc__)
    print("| video | frames × d | pairs | kind | ms per overlap | of which binning |")
    print("|---|---|---|---|---|---|")
    for video, path in runs(args.videos, 6):
        R = load_trajectory(path, "training")[0]
        with np.load(path) as z:
            names = [n for n in RUN_TRAJECTORIES if n in z.files and n not in ("training", "reference")]
        generated = [load_trajectory(path, n)[0] for n in names]
        for kind, prepare in (("position", lambda X: X), ("speed", compare.speed)):
            ref, gens = prepare(R), [prepare(G) for G in generated]
            edges = compare._reference(ref, "upper")[2]           # built once, as in a run
            total = best_of(args.repeat, lambda: [compare._overlap(ref, G, "upper") for G in gens])[0] / len(gens)
            binning = best_of(args.repeat, lambda: [compare._codes(G, edges) for G in gens])[0] / len(gens)
            print(f"| {video} | {R.shape[0]} × {R.shape[1]} | {R.shape[1] * (R.shape[1] - 1) // 2} | {kind} | "
                  f"{total * 1e3:.1f} | {binning / total:.0%} |", flush=True)


if __name__ == "__main__":
    main()

"""How long each baseline of the registry takes to fit and sample, on the built runs.

For each video of the last ``make book`` (``_build/results/NAME/trajectories.npz``), each generator
of :data:`replicate.generators.BASELINES` is fitted to the training trajectory and samples as many
frames: printed, the best of ``--repeat`` times of each (the scores are the book's: its page
*Beyond the paper: stronger baselines*).

    OPENBLAS_NUM_THREADS=1 python bench/baseline_speed.py [--videos no dialog cap12_edit] [--repeat 3]
"""

import argparse
import time
from pathlib import Path

from replicate.archives import load_trajectory
from replicate.generators import BASELINES, TITLES

ROOT = Path(__file__).resolve().parent.parent


def best_of(repeat: int, fn):
    """The shortest of ``repeat`` timings of ``fn()`` (seconds), and its last result."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--videos", nargs="+", default=["no", "expressions", "dialog", "stress", "cap12_edit", "cap13_edit2"])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print("| video | frames × d | generator | fit (s) | sample (s) |")
    print("|---|---|---|---|---|")
    for name in args.videos:
        path = ROOT / "_build" / "results" / name / "trajectories.npz"
        if not path.is_file():
            print(f"| {name} | (no {path.relative_to(ROOT)}: run make book) | | | |")
            continue
        Y, fps = load_trajectory(path)
        for m, cls in BASELINES.items():
            fit, model = best_of(args.repeat, lambda: cls().fit(Y, fps))
            sample = best_of(args.repeat, lambda: model.sample(len(Y), rng=0))[0] if model.is_stable() else float("nan")
            print(f"| {name} | {len(Y)} × {Y.shape[1]} | {TITLES[m]} | {fit:.2f} | {sample:.2f} |")


if __name__ == "__main__":
    main()

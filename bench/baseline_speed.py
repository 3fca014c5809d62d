"""How long each baseline of the registry takes to fit and sample, on the built runs.

For each video of the last ``make book`` (``_build/results/NAME/trajectories.npz``), each generator
of :data:`replicate.generators.BASELINES` is fitted to the training trajectory and samples as many
frames: printed, the best of ``--repeat`` times of each (the scores are the book's: its page
*Beyond the paper: stronger baselines*).

    OPENBLAS_NUM_THREADS=1 python bench/baseline_speed.py [--videos no dialog cap12_edit] [--repeat 3]
"""

from _built_runs import arguments, best_of, runs
from replicate.archives import load_trajectory
from replicate.generators import BASELINES, TITLES


def main():
    args = arguments(__doc__)
    print("| video | frames × d | generator | fit (s) | sample (s) |")
    print("|---|---|---|---|---|")
    for name, path in runs(args.videos, 5):
        Y, fps = load_trajectory(path)
        for m, cls in BASELINES.items():
            fit, model = best_of(args.repeat, lambda: cls().fit(Y, fps))
            sample = best_of(args.repeat, lambda: model.sample(len(Y), rng=0))[0] if model.is_stable() else float("nan")
            print(f"| {name} | {len(Y)} × {Y.shape[1]} | {TITLES[m]} | {fit:.2f} | {sample:.2f} |")


if __name__ == "__main__":
    main()

"""Short clips as a user brings them: every window of 150-600 frames (every 150th start) of the
last ``make book``'s trajectories, evaluated (2 seeds, the 60/40 split) and scored over three
folds (1 seed). Prints, per window, the AR(2) fit it took or the error that refused it.

    python bench/short_windows.py [--videos cap12_edit cap13_edit2]
"""

import argparse

import numpy as np

from _built_runs import runs
from replicate.errors import InputError
from replicate.evaluation import evaluate, folds

LENGTHS = (150, 250, 400, 600)
STEP = 150


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--videos", nargs="+", default=["cap12_edit", "cap13_edit2"])
    print("| video | frames | AR(2) of the whole window (or why it was refused) |\n|---|---|---|")
    for name, path in runs(ap.parse_args().videos, 3):
        with np.load(path) as z:
            Y, fps = z["training"], float(z["fps"])
        for length in LENGTHS:
            for a in range(0, len(Y) - length + 1, STEP):
                try:
                    ev = evaluate(Y[a:a + length], fps, n_seeds=2)[0]
                    folds(Y[a:a + length], fps, n_seeds=1)
                    ar2 = ev.baselines["training"]["ar2"]
                    outcome = f"{ar2['estimator']}, spectral radius {ar2['spectral_radius']:.3f}"
                except InputError as err:
                    outcome = f"refused: {err}"
                print(f"| {name} | {a}–{a + length} | {outcome} |", flush=True)


if __name__ == "__main__":
    main()

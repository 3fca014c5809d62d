"""What each part of a generated trajectory does to its scores: the pieces laid end to end, the
junction corrections, and the members' misfits (the residual), on the book's built runs.

For each run of ``RESULTS`` (default ``_build/results``, written by ``make book``), the model is
fitted to the training trajectory (its first 60% where the run has no second take) and every seed
is drawn once and joined four ways (``BehaviourModel.sample_junctions``). Printed per way, as
means over the seeds: the training and held-out position and speed overlaps, the acceleration
power above 5 Hz against the training's, and the held-out speed overlap's difference from the
pieces laid end to end, with its standard error.

    python bench/residual_sources.py [--results DIR] [--seeds N] [--videos NAME,...]
"""

import argparse
from pathlib import Path

import numpy as np

from replicate.behaviour import BehaviourModel
from replicate.compare import compare
from replicate.evaluation import TRAIN_SHARE
from replicate.measures import high_frequency_ratio

#: (title, junction, residual) of each way the same draw is joined.
WAYS = (("pieces end to end", "none", False), ("+ junctions", "smooth", False),
        ("pieces + misfits", "none", True), ("+ both (default)", "smooth", True))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="_build/results")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--videos", default="no,expressions,stress,cap12_edit,cap13_edit2")
    args = ap.parse_args()
    for video in args.videos.split(","):
        with np.load(Path(args.results) / video / "trajectories.npz") as z:
            Y, fps = z["training"], float(z["fps"])
            if "reference" in z.files:
                train, held = Y, z["reference"]
            else:
                n = int(round(TRAIN_SHARE * len(Y)))
                train, held = Y[:n], Y[n:]
        model = BehaviourModel().fit(train, fps)
        scores = {title: [] for title, _, _ in WAYS}
        for seed in range(args.seeds):
            for title, junction, residual in WAYS:
                X = model.sample_junctions(len(train), seed, (junction,), residual=residual)[junction][0]
                t, h = compare(train, X), compare(held, X)
                scores[title].append([t["position"].mu, t["speed"].mu, h["position"].mu, h["speed"].mu,
                                      high_frequency_ratio(X, train, fps)])
        print(f"{video}: {len(train)} training frames, {len(held)} held out, {args.seeds} seeds")
        print(f"  {'':20s} {'position':>9s} {'speed':>7s} {'held-out position':>18s} {'speed':>7s} "
              f"{'>5 Hz':>6s}  held-out speed vs end to end")
        base = np.array(scores[WAYS[0][0]])
        for title, rows in scores.items():
            r = np.array(rows)
            gain = r[:, 3] - base[:, 3]
            se = gain.std(ddof=1) / np.sqrt(len(gain)) if len(gain) > 1 else 0.0
            m = r.mean(axis=0)
            print(f"  {title:20s} {m[0]:9.4f} {m[1]:7.4f} {m[2]:18.4f} {m[3]:7.4f} {m[4]:6.2f}  "
                  f"{gain.mean():+.4f} ± {se:.4f}")


if __name__ == "__main__":
    main()

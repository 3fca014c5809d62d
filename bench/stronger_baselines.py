"""The stronger baselines on the built runs: AR(2), VAR(p) with its order by AIC, and video textures.

For each video of the last ``make book`` (``_build/results/NAME/trajectories.npz``), each generator
is fitted to the training trajectory and scored against it and against the held-out data (the
second take, or the last 40% of a real clip, which the generators then do not see). Printed per
generator: training and held-out position / speed overlaps (mean over ``--seeds``), the share of
generated frames lying on a training frame (:func:`replicate.measures.memorisation`), VAR's order
and its cap, and the fit's time; an unstable fit is said so and not scored.

    python bench/stronger_baselines.py [--videos no expressions dialog stress cap12_edit cap13_edit2] [--seeds 3]
"""

import argparse
import time
from pathlib import Path

import numpy as np

from replicate.archives import load_trajectory
from replicate.baselines import AR2, VAR
from replicate.compare import compare
from replicate.evaluation import TRAIN_SHARE
from replicate.measures import memorisation
from replicate.video_textures import VideoTextures

ROOT = Path(__file__).resolve().parent.parent
GENERATORS = (("AR(2)", AR2), ("VAR(p)", VAR), ("video textures", VideoTextures))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--videos", nargs="+", default=["no", "expressions", "dialog", "stress", "cap12_edit", "cap13_edit2"])
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    print("| video | generator | training position / speed | held-out position / speed | on a training frame | fit |")
    print("|---|---|---|---|---|---|")
    for name in args.videos:
        path = ROOT / "_build" / "results" / name / "trajectories.npz"
        if not path.is_file():
            print(f"| {name} | (no {path.relative_to(ROOT)}: run make book) | | | | |")
            continue
        Y, fps = load_trajectory(path)
        with np.load(path) as z:
            reference = load_trajectory(path, "reference")[0] if "reference" in z.files else None
        n = int(round(TRAIN_SHARE * len(Y)))
        train, held = (Y, reference) if reference is not None else (Y[:n], Y[n:])
        for title, cls in GENERATORS:
            t = time.perf_counter()
            model = cls().fit(train, fps)
            fit = time.perf_counter() - t
            if isinstance(model, VAR):
                title = f"VAR({model.order_}), cap {model.max_order_}"
            if not model.is_stable():
                print(f"| {name} | {title} | unstable: left out | | | {fit:.1f} s |")
                continue
            scores = []
            for seed in range(args.seeds):
                X = model.sample(len(train), rng=seed)[0]
                a, b = compare(train, X), compare(held, X)
                scores.append((a["position"].mu, a["speed"].mu, b["position"].mu, b["speed"].mu, memorisation(X, train)))
            m = np.mean(scores, axis=0)
            print(f"| {name} | {title} | {m[0]:.3f} / {m[1]:.3f} | {m[2]:.3f} / {m[3]:.3f} | {m[4]:.0%} | {fit:.1f} s |")


if __name__ == "__main__":
    main()

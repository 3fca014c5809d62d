"""What each group density does to a video's claims: the Gaussian of the members' frames (the
default), the paper's Gaussian and the kernel density, on the book's built trajectories.

For each run of ``RESULTS`` (default ``_build/results``, written by ``make book``) and, with
``--marks``, each real clip's dlib landmarks (``_build/real/<clip>/every1``), the full evaluation
(:func:`replicate.evaluation.evaluate`: held out against the second take, or the last 40%) is run
once per density with the same seeds. Printed per density: the spread ratios' range over modes
1-6 (target 0.85-1.15), held-out position and speed, the acceleration power above 5 Hz against the
training's (0.7-1.3), the junction/within step ratio (the training's own in brackets) and the share
of generated frames on a training frame.

    python bench/group_densities.py [--results DIR] [--seeds N] [--videos NAME,...] [--dialog-frames N] [--marks]
"""

import argparse
from pathlib import Path

import numpy as np

from replicate.behaviour.groups import DENSITIES
from replicate.evaluation import evaluate


def trajectories(results: Path, videos: list[str], dialog_frames: int, marks: bool):
    """``(label, Y, fps, reference)`` of each built run, and of each real clip's landmarks."""
    from replicate.landmarks import read_annotation_folder, shape_trajectory

    for video in videos:
        with np.load(results / video / "trajectories.npz") as z:
            Y, fps = z["training"], float(z["fps"])
            reference = z["reference"] if "reference" in z.files else None
        if len(Y) > dialog_frames:
            Y = Y[:dialog_frames]
            reference = None if reference is None else reference[:dialog_frames]
        yield video, Y, fps, reference
        folder = results.parent / "real" / video / "every1"
        if marks and folder.is_dir():
            yield f"{video} landmarks", shape_trajectory(*read_annotation_folder(folder), n_frames=len(Y))[0], fps, None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="_build/results")
    ap.add_argument("--seeds", type=int, default=None, help="default: as the book, from the length")
    ap.add_argument("--videos", default="no,expressions,dialog,stress,cap12_edit,cap13_edit2")
    ap.add_argument("--dialog-frames", type=int, default=3000, help="longer runs are cut to this")
    ap.add_argument("--marks", action="store_true", help="also the real clips' dlib landmarks")
    args = ap.parse_args()
    print("| trajectory | groups | spread, modes 1-6 | held-out position | held-out speed | "
          "power above 5 Hz | junction (training's) | on a training frame |")
    print("|---|---|---|---|---|---|---|---|")
    for label, Y, fps, reference in trajectories(Path(args.results), args.videos.split(","), args.dialog_frames, args.marks):
        for density in DENSITIES:
            r = evaluate(Y, fps, reference=reference, n_seeds=args.seeds, group_density=density)[0]
            held, c, disp = r.table("heldout")["ours"], r.claims, r.dispersion["ours"]
            print(f"| {label} | {density} | {min(disp):.2f}-{max(disp):.2f} | {held['position'].mean:.3f} | "
                  f"{held['speed'].mean:.3f} | {c['jitter_ours']:.2f} | {c['jump_ratio_ours']:.2f} "
                  f"({c['jump_ratio_training']:.2f}) | {r.memorisation['ours']:.2%} |", flush=True)


if __name__ == "__main__":
    main()

"""Check on real footage: the tracker judged on frames between those its AAM was built from.

For each real talking-face video (../shared/data/real by default), dlib marks every
``--every // 2``-th frame; the model is built from the frames that are multiples of ``--every``,
at the AAM's default capacity and at the one validated on those frames
(:func:`replicate.aam.capacity.select_capacity`), every frame is tracked from frame 0's marks,
and the tracker's landmarks are compared with dlib's on the frames half-way between. dlib is
itself an estimate, so the error is a disagreement between two trackers, not an error against
truth; the shape model's floor (dlib's landmarks projected onto its modes) is printed beside it.
Needs dlib (pip install -r requirements-dlib.txt).

    python bench/aam_real.py [--videos DIR] [--every 10]
"""

import argparse
import tempfile
import time
from pathlib import Path

from replicate.aam.accuracy import CAPACITIES, accuracy_between_annotations
from replicate.annotate import annotate_video

ROOT = Path(__file__).resolve().parent.parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--videos", default=str(ROOT.parent / "shared" / "data" / "real"))
    ap.add_argument("--every", type=int, default=10, help="even; frames that are multiples of it build the model")
    args = ap.parse_args()
    videos = sorted(Path(args.videos).glob("*.mp4"))
    if not videos:
        print(f"no videos in {args.videos}")
        return
    for path in videos:
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            try:
                marked = annotate_video(path, Path(tmp) / "marks", every=args.every // 2, progress=False)
            except ImportError as err:
                print(f"skipped: {err}")
                return
            annotate_s = time.perf_counter() - t
            a = accuracy_between_annotations(path, Path(tmp) / "marks", every=args.every)
        print(f"{path.name}: {a['frames']} frames; dlib marked {len(marked)} in {annotate_s:.1f} s; "
              f"built from {a['train_frames']}, judged on {a['test_frames']} (% of the inter-ocular distance):")
        for cap in CAPACITIES:
            r = a[cap]
            st = r["capacity"]["settings"]
            print(f"  {cap:8s} shape/texture/combined {st['shape_variance']:.3f}/{st['texture_variance']:.3f}/"
                  f"{st['combined_variance']:.3f}, {st['n_pixels']} samples, {r['n_params']} params: mean "
                  f"{100 * r['mean']:.2f}, p95 {100 * r['p95']:.2f}, max {100 * r['max']:.2f}; shape model's floor "
                  f"{100 * r['floor_mean']:.2f}; {r['global_searches']} global searches; {r['fps']:.0f} frames/s")


if __name__ == "__main__":
    main()

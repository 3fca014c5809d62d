"""Check on real footage: the tracker judged on frames between those its AAM was built from.

For each real talking-face video (../shared/data/real by default), dlib marks every
``--every // 2``-th frame; the model is built from the frames that are multiples of ``--every``,
at the AAM's default capacity and at the one validated on those frames
(:func:`replicate.aam.capacity.select_capacity`), every frame is tracked from frame 0's marks,
and the tracker's landmarks are compared with dlib's on the frames half-way between. dlib is
itself an estimate, so the error is a disagreement between two trackers, not an error against
truth; the shape model's floor (dlib's landmarks projected onto its modes) is printed beside it.

Then the costs of ``replicate track`` on one core, in CPU seconds: the capacity validation on
every marked frame, and the tracking at the validated capacity (the frames decoded first:
decoding is not tracking). Targets: tracking at least 275 frames/s, and the validation at most
twice the tracking of 1000 frames. ``--size 720x576`` resizes the videos first (the targets'
frame size; the real clips are 400x300). Needs dlib (pip install -r requirements-dlib.txt).

    python bench/aam_real.py [--videos DIR] [--every 10] [--size WxH]

``--every 54`` marks about 50 frames of a 1337-frame clip, as in the targets' measurement.
"""

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")        # one core, as the targets say
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402

from replicate.aam import AAMTracker  # noqa: E402
from replicate.aam.accuracy import CAPACITIES, accuracy_between_annotations  # noqa: E402
from replicate.aam.build import build_model  # noqa: E402
from replicate.aam.capacity import select_capacity  # noqa: E402
from replicate.annotate import annotate_video  # noqa: E402
from replicate.landmarks import read_annotation_folder  # noqa: E402
from replicate.video import VideoReader, VideoWriter  # noqa: E402

cv2.setNumThreads(1)
ROOT = Path(__file__).resolve().parent.parent
#: Tracking speed at the validated capacity, frames/s on one core.
TARGET_FPS = 275
#: Capacity validation's CPU time at most this many times that of tracking 1000 frames.
TARGET_RATIO = 2.0


def resized(path: Path, size: tuple[int, int], folder: Path) -> Path:
    """A copy of the video at ``path`` with its frames resized to ``size`` ``(width, height)``."""
    reader = VideoReader(path)
    out = folder / path.name
    with VideoWriter(out, reader.fps, size) as w:
        for frame in reader:
            w.write(cv2.resize(frame, size, interpolation=cv2.INTER_LINEAR))
    return out


def costs(video: Path, marks: Path) -> None:
    """Print the CPU time of validating the capacity on every marked frame and of tracking every
    frame at the validated capacity, against the targets."""
    index, shapes = read_annotation_folder(marks)
    reader = VideoReader(video)
    images = reader.read(index)
    t = time.process_time()
    chosen = select_capacity(images, shapes)
    validation = time.process_time() - t
    fitter = build_model(images, shapes, **chosen.settings)
    frames = list(reader)
    t = time.process_time()
    tracked = AAMTracker(fitter).track(frames, shapes[0], progress=False)
    tracking = time.process_time() - t
    fps = len(frames) / tracking
    ratio = validation / (1000 / fps)
    fitted = sum(r["error_mean"] is not None for r in chosen.curve)
    print(f"  costs on one core ({len(index)} marked frames, {len(frames)} frames of {reader.size[0]}x{reader.size[1]}): "
          f"capacity validation {validation:.1f} s of CPU over {len(chosen.curve)} settings ({fitted} fitted); "
          f"tracking at it ({fitter.model.n_params} parameters) {tracking:.1f} s, {fps:.0f} frames/s, "
          f"{int(tracked.global_search.sum())} global searches")
    print(f"  target tracking >= {TARGET_FPS} frames/s: {fps:.0f}: {'PASS' if fps >= TARGET_FPS else 'MISS'}; "
          f"target validation <= {TARGET_RATIO:g} x tracking 1000 frames: {ratio:.2f}: "
          f"{'PASS' if ratio <= TARGET_RATIO else 'MISS'}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--videos", default=str(ROOT.parent / "shared" / "data" / "real"))
    ap.add_argument("--every", type=int, default=10, help="even; frames that are multiples of it build the model")
    ap.add_argument("--size", default=None, help="WIDTHxHEIGHT to resize the videos to first (e.g. 720x576)")
    args = ap.parse_args()
    videos = sorted(Path(args.videos).glob("*.mp4"))
    if not videos:
        print(f"no videos in {args.videos}")
        return
    for path in videos:
        with tempfile.TemporaryDirectory() as tmp:
            if args.size:
                path = resized(path, tuple(int(v) for v in args.size.lower().split("x")), Path(tmp))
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
            costs(path, Path(tmp) / "marks")


if __name__ == "__main__":
    main()

"""Benchmark: build an AAM from the sparse annotations and track every frame, on one core.

Prints the build time (capacity validation, model and fitter), the chosen capacity, the
tracking speed in frames per second on one core and the time per search iteration, and the
accuracy against the ground-truth landmarks (mean, 95th percentile, longest run above 5% of the
inter-ocular distance, global searches), for each synthetic video in data/synth (run `make data`
first), and for the dialog upscaled to 720x576 (frames and annotations, in memory). Targets:
tracking at least 250 frames/s on the 320x240 dialog and 200 frames/s at 720x576, one core.

    python bench/aam_speed.py [--data data/synth] [--frames N]
"""

import argparse
import itertools
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")        # one core, as the target says
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from replicate.aam import AAMTracker, build_from_annotations  # noqa: E402
from replicate.aam.diagnostics import landmark_errors, longest_run  # noqa: E402
from replicate.video import VideoReader  # noqa: E402

cv2.setNumThreads(1)


def report(name, fitter, build, frames, truth, target=None):
    """Track ``frames`` from ``truth[0]`` and print the figures for one video, and whether its
    tracking speed meets ``target`` frames per second (PASS or MISS), if one is given."""
    t = time.perf_counter()
    result = AAMTracker(fitter).track(frames, truth[0], progress=False)
    track = time.perf_counter() - t
    err = landmark_errors(result.shapes, truth)
    iters = result.n_iterations.sum()
    m = fitter.model
    st = m.capacity_["settings"]
    print(f"{name}: built in {build:.1f} s (capacity {m.capacity_['how']}: shape/texture/combined "
          f"{st['shape_variance']}/{st['texture_variance']}/{st['combined_variance']}, {m.n_params} params, "
          f"{m.frame_.n_samples} samples); tracked {len(frames)} frames at {len(frames) / track:.0f} frames/s on one "
          f"core, {1e3 * track / max(iters, 1):.2f} ms per iteration; error mean {100 * err.mean():.2f}%, "
          f"p95 {100 * np.percentile(err, 95):.2f}%, max {100 * err.max():.2f}% of the inter-ocular distance; "
          f"longest run above 5%: {longest_run(err > 0.05)} frames; global searches: {int(result.global_search.sum())}")
    if target is not None:
        speed = len(frames) / track
        print(f"  target >= {target} frames/s on one core: {speed:.0f}: {'PASS' if speed >= target else 'MISS'}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parent.parent / "data" / "synth"))
    ap.add_argument("--frames", type=int, default=None, help="track only the first N frames")
    args = ap.parse_args()
    for scenario in ("no", "expressions", "dialog"):
        folder = Path(args.data) / scenario
        if not (folder / "video.mp4").is_file():
            print(f"{scenario}: no data in {folder}; run `make data`")
            continue
        reader = VideoReader(folder / "video.mp4")
        n = min(args.frames or len(reader), len(reader))
        frames = list(itertools.islice(reader, n))          # decoded first: decoding is not tracking
        truth = np.load(folder / "landmarks.npy")[:n]
        t = time.perf_counter()
        fitter, _, _ = build_from_annotations(folder / "video.mp4", folder / "annotations")
        report(f"{scenario} ({reader.size[0]}x{reader.size[1]})", fitter, time.perf_counter() - t, frames, truth,
               target=250 if scenario == "dialog" else None)
        if scenario == "dialog":
            large(folder, frames[:1000], truth[:1000])


def large(folder, frames, truth, size=(720, 576)):
    """The dialog upscaled to ``size``: its annotated frames and landmarks, and ``frames``."""
    from replicate.aam.build import build_model
    from replicate.landmarks import read_annotation_folder

    h, w = frames[0].shape[:2]
    k = np.array([size[0] / w, size[1] / h])
    up = lambda f: cv2.resize(f, size, interpolation=cv2.INTER_LINEAR)
    annotated, shapes = read_annotation_folder(folder / "annotations")
    t = time.perf_counter()
    images = [up(f) for f in VideoReader(folder / "video.mp4").read(annotated)]
    fitter = build_model(images, shapes * k)
    report(f"dialog ({size[0]}x{size[1]}, upscaled)", fitter, time.perf_counter() - t, [up(f) for f in frames],
           truth * k, target=200)


if __name__ == "__main__":
    main()

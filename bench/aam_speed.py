"""Benchmark: build an AAM from the sparse annotations and track every frame, on one core.

Prints the build time (model and fitter), the tracking speed in frames per second and the time
per search iteration, and the accuracy against the ground-truth landmarks (mean, 95th
percentile, longest run above 5% of the inter-ocular distance, global searches), for each
synthetic video in data/synth (run `make data` first). Targets: build within 10 s, tracking at
least 200 frames/s.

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
from replicate.aam.evaluate import landmark_errors, longest_run  # noqa: E402
from replicate.video import VideoReader  # noqa: E402

cv2.setNumThreads(1)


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
        t = time.perf_counter()
        fitter, frames, _ = build_from_annotations(folder / "video.mp4", folder / "annotations")
        build = time.perf_counter() - t
        reader = VideoReader(folder / "video.mp4")
        n = min(args.frames or len(reader), len(reader))
        truth = np.load(folder / "landmarks.npy")[:n]
        t = time.perf_counter()                             # decoding is not tracking: time it apart
        for _ in itertools.islice(reader, n):
            pass
        decode = time.perf_counter() - t
        t = time.perf_counter()
        result = AAMTracker(fitter).track(itertools.islice(reader, n), truth[0], n_frames=n, progress=False)
        track = time.perf_counter() - t - decode
        err = landmark_errors(result.shapes, truth)
        iters = result.n_iterations.sum()
        print(f"{scenario}: built from {len(frames)} frames in {build:.1f} s "
              f"({fitter.model.n_params} params, {fitter.model.frame_.n_samples} samples); "
              f"tracked {n} frames at {n / track:.0f} frames/s, {1e3 * track / max(iters, 1):.2f} ms per iteration; "
              f"error mean {100 * err.mean():.2f}%, p95 {100 * np.percentile(err, 95):.2f}%, "
              f"max {100 * err.max():.2f}% of the inter-ocular distance; longest run above 5%: "
              f"{longest_run(err > 0.05)} frames; global searches: {int(result.global_search.sum())}")


if __name__ == "__main__":
    main()

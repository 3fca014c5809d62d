"""Check on real footage: an AAM built from dlib-annotated frames, tracking every frame.

For each real talking-face video (../shared/data/real by default), dlib annotates every
``--every``-th frame; the model is built from those, every frame is tracked, and the tracker's
landmarks are compared with dlib's on frames the model was not built from (the frames half-way
between annotated ones). dlib is itself an estimate, so the error is a disagreement between two
trackers, not an error against truth. Needs dlib (pip install -r requirements-dlib.txt).

    python bench/aam_real.py [--videos DIR] [--every 10]
"""

import argparse
import time
from pathlib import Path

import numpy as np

from replicate.aam import AAMFitter, AAMTracker, AAM
from replicate.aam.evaluate import landmark_errors, longest_run
from replicate.annotate import DlibAnnotator
from replicate.video import VideoReader

ROOT = Path(__file__).resolve().parent.parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--videos", default=str(ROOT.parent / "shared" / "data" / "real"))
    ap.add_argument("--every", type=int, default=10)
    args = ap.parse_args()
    videos = sorted(Path(args.videos).glob("*.mp4"))
    if not videos:
        print(f"no videos in {args.videos}")
        return
    try:
        annotate = DlibAnnotator()
    except ImportError as err:
        print(f"skipped: {err}")
        return
    for path in videos:
        frames = list(VideoReader(path))
        t = time.perf_counter()
        train = [i for i in range(0, len(frames), args.every)]
        test = [i + args.every // 2 for i in train if i + args.every // 2 < len(frames)]
        marks = {i: annotate(frames[i]) for i in train + test}
        annotate_s = time.perf_counter() - t
        train = [i for i in train if marks[i] is not None]
        test = [i for i in test if marks[i] is not None]
        if not train or train[0] != 0:
            print(f"{path.name}: dlib found no face in frame 0; skipped")
            continue
        t = time.perf_counter()
        images, shapes = [frames[i] for i in train], np.stack([marks[i] for i in train])
        fitter = AAMFitter(AAM().fit(images, shapes)).train(images, shapes)
        build_s = time.perf_counter() - t
        t = time.perf_counter()
        result = AAMTracker(fitter).track(frames, shapes[0], progress=False)
        track_s = time.perf_counter() - t
        err = landmark_errors(result.shapes[test], np.stack([marks[i] for i in test]))
        print(f"{path.name}: {len(frames)} frames; dlib annotated {len(train)} for training and {len(test)} "
              f"for testing in {annotate_s:.1f} s; built in {build_s:.1f} s ({fitter.model.n_params} params); "
              f"tracked at {len(frames) / track_s:.0f} frames/s with {int(result.global_search.sum())} global "
              f"searches; disagreement with dlib on the test frames: mean {100 * err.mean():.2f}%, "
              f"median {100 * np.median(err):.2f}%, p95 {100 * np.percentile(err, 95):.2f}% of the "
              f"inter-ocular distance; test frames above 5%: {int((err > 0.05).sum())}; longest run of "
              f"frames with error above threshold: {longest_run(result.errors > AAMTracker(fitter).threshold)}")


if __name__ == "__main__":
    main()

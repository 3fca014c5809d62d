"""Diagnosis: digests of every stage of Table 1's dialog row, to find where two machines part.

Table 1 in CI (tests/test_table1.py) runs the dialog at 3000 frames. On two CPUs its values can
differ although each machine repeats its own to the last bit; the 3000 frames amplify a tiny
difference anywhere upstream into overlaps that differ by hundredths. This script runs the same
stages one by one (simulate, render, encode, decode, build the AAM and track, fit the behaviour
model, score) and prints a digest of each stage's output, with the libraries' CPU dispatch as
they report it. Run it on both machines and compare: the first stage whose digest differs is
where to look.

    make fingerprint        # prints, and writes tests/fingerprints/<this machine's kind>.json
    make fingerprint COMPARE=tests/fingerprints/<another kind>.json

Each record of a stage holds the SHA-1 of its arrays' bytes and, for floating-point output, the
sum of its absolute values (for the size of a difference, not only its presence).
"""

import argparse
import hashlib
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

from table_run import cpu_kind, numpy_active_targets

#: The environment variables that hold the libraries' dispatch (Makefile).
PINS = ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "NPY_DISABLE_CPU_FEATURES", "OPENCV_FOR_THREADS_NUM")
SCENARIO, FRAMES = "dialog", 3000       # as table_run.py's dialog


def digest(*arrays) -> dict:
    """SHA-1 of the arrays' bytes (shape and dtype included) and the sum of their absolute values.

    ``arrays`` may be iterators of arrays (frames), digested one at a time."""
    h, total = hashlib.sha1(), 0.0
    for a in (x for item in arrays for x in (item if not isinstance(item, np.ndarray) else [item])):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())
        total += float(np.abs(a.astype(float)).sum())
    return {"sha1": h.hexdigest()[:16], "abs_sum": total}


def model_arrays(obj, depth: int = 3) -> list:
    """Every ndarray held by ``obj``'s attributes, in attribute order, down to ``depth`` levels."""
    if isinstance(obj, np.ndarray):
        return [obj]
    if depth == 0 or not hasattr(obj, "__dict__"):
        return []
    return [a for k in sorted(vars(obj)) for a in model_arrays(getattr(obj, k), depth - 1)]


def dispatch() -> dict:
    """What each numerical library picked on this CPU, as it reports it."""
    import cv2

    from replicate.video import _x264_asm, cpu_info

    return {"cpu": cpu_info().get("model name", platform.processor()), "kind": cpu_kind(),
            "numpy_active": numpy_active_targets(),
            "pins": {k: os.environ.get(k) for k in PINS},
            "ipp": cv2.ipp.getIppVersion() if cv2.ipp.useIPP() else "off",
            "ffmpeg_cpu_flags": _ffmpeg_cpu_flags(),
            "x264": _x264_asm()}


def _ffmpeg_cpu_flags() -> str | None:
    """``av_get_cpu_flags()`` of the FFmpeg that OpenCV's wheel bundles (its decoder's dispatch)."""
    import ctypes

    import cv2

    libs = sorted(Path(cv2.__file__).parent.parent.glob("opencv*.libs/libavutil-*.so*"))
    return hex(ctypes.CDLL(str(libs[0])).av_get_cpu_flags()) if libs else None


def stages(workdir: Path, frames: int = FRAMES):
    """Yield ``(stage, record)`` for each stage of the dialog row (``frames`` long), in pipeline order."""
    from data_synth.generate import render_sequence, simulate
    from data_synth.render import Renderer
    from replicate import evaluation, tracking_cache
    from replicate.video import VideoReader

    _, controls, pose = simulate(SCENARIO, 1, frames, 25.0)
    yield "simulate", digest(controls, pose)
    renderer = Renderer((320, 240), noise_seed=1)
    points = []
    images = (points.append(pt) or image for image, pt in
              (renderer.render(c, p, i) for i, (c, p) in enumerate(zip(controls, pose))))
    yield "render", {**digest(images), "landmarks": digest(np.stack(points))}
    for seed in (1, 2):
        render_sequence(SCENARIO, workdir / f"take{seed}", seed=seed, n_frames=frames, progress=False)
    video = (workdir / "take1" / "video.mp4").read_bytes()
    yield "encode", {"sha1": hashlib.sha1(video).hexdigest()[:16], "bytes": len(video)}
    yield "decode", digest(iter(VideoReader(workdir / "take1" / "video.mp4")))
    tracked = tracking_cache.track_video(workdir / "take1" / "video.mp4", workdir / "take1" / "annotations")
    yield "aam", digest(*model_arrays(tracked.fitter))
    yield "track", digest(tracked.result.c, tracked.result.T)
    take2 = tracking_cache.track_take(tracked, workdir / "take2" / "video.mp4", workdir / "take2" / "annotations")
    yield "track take 2", digest(take2.c, take2.T)
    results, models, _ = evaluation.evaluate(tracked.result.c, tracked.fps, reference=take2.c)
    bm = models["behaviour"]
    yield "segmentation", digest(bm.pieces_)
    yield "groups", digest(bm.labels_, *[a for g in bm.groups_ for a in model_arrays(g)])
    scores = json.dumps(results["scores"], sort_keys=True)
    yield "scores", {"sha1": hashlib.sha1(scores.encode()).hexdigest()[:16],
                     "training_ours_position": results["scores"]["training"]["ours"]["position"]["mu"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, help="write the record here (JSON; default tests/fingerprints/<kind>.json, table_run.cpu_kind)")
    ap.add_argument("--frames", type=int, default=FRAMES,
                    help=f"the dialog's length (default {FRAMES}, Table 1's; shorter for an emulator)")
    ap.add_argument("--compare", type=Path, help="another machine's record: report the first stage that differs")
    args = ap.parse_args()
    other = json.loads(args.compare.read_text()) if args.compare else None
    record = {"dispatch": dispatch(), "frames": args.frames, "stages": {}}
    print(json.dumps(record["dispatch"], indent=1))
    with tempfile.TemporaryDirectory() as tmp:
        for stage, r in stages(Path(tmp), args.frames):
            record["stages"][stage] = r
            verdict = ""
            if other is not None:
                theirs = other["stages"].get(stage, {})
                verdict = "  same" if theirs.get("sha1") == r["sha1"] else f"  DIFFERS (theirs {theirs})"
            print(f"{stage:>14}: {r}{verdict}", flush=True)
    from replicate.io import write_text_atomic
    out = args.out or Path(__file__).parent / "fingerprints" / f"{cpu_kind()}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, json.dumps(record, indent=1) + "\n")
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

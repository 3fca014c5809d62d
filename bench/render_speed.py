"""Benchmark: render and encode the 20000-frame dialog, and time the stages of one frame.

Prints frames per second for the whole job (rendering in every core, H.264 encoding, joining)
and the CPU time per frame of rendering alone and of encoding alone (this process's and the
ffmpeg child's), on one core: on a shared machine the CPU time is the work, the wall time also
the waiting. The target is the whole dialog in at most 60 s on a 2-core machine.

    python bench/render_speed.py [--frames N] [--size WxH]
"""

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path


from data_synth.generate import parse_size, render_sequence, simulate
from data_synth.render import Renderer
from replicate.video import VideoWriter


def _children_cpu() -> float:
    """CPU seconds of this process's finished children (the encoder's ffmpeg once closed)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--size", default="320x240")
    args = ap.parse_args()
    size = parse_size(args.size)

    _, controls, pose = simulate("dialog", seed=1, n_frames=min(args.frames, 1000))
    renderer = Renderer(size)
    t = time.process_time()
    frames = [renderer.render(c, p, i)[0] for i, (c, p) in enumerate(zip(controls, pose))]
    render_ms = (time.process_time() - t) / len(frames) * 1e3
    with tempfile.TemporaryDirectory() as tmp:
        t, child = time.process_time(), _children_cpu()
        with VideoWriter(Path(tmp) / "v.mp4", 25, size) as out:
            for f in frames:
                out.write(f)
        encode_ms = (time.process_time() - t + _children_cpu() - child) / len(frames) * 1e3
        print(f"one core, {size[0]}x{size[1]}, CPU: render {render_ms:.2f} ms/frame, "
              f"encode {encode_ms:.2f} ms/frame ({1e3 / (render_ms + encode_ms):.0f} frames/s)")

        t = time.perf_counter()
        render_sequence("dialog", Path(tmp) / "dialog", seed=1, n_frames=args.frames, size=size,
                        progress=False)
        dt = time.perf_counter() - t
        print(f"dialog, {args.frames} frames on {os.cpu_count()} cores: {dt:.1f} s, "
              f"{args.frames / dt:.0f} frames/s (target: 20000 frames in 60 s, 333 frames/s): "
              f"{'PASS' if args.frames / dt >= 20000 / 60 else 'MISS'}")


if __name__ == "__main__":
    main()

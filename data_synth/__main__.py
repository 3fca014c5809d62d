"""Command line: ``python -m data_synth SCENARIO --seed S --out DIR [--frames N] [--size WxH]``."""

from __future__ import annotations

import argparse
import sys
import time

from .behaviour import SCENARIOS
from .generate import parse_size, render_sequence


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m data_synth",
        description="Render a synthetic talking-face video with ground-truth landmarks, pose, "
                    "action timeline and sparse .pts annotations. Re-running with the same "
                    "arguments leaves an up-to-date folder alone.")
    parser.add_argument("scenario", help=f"one of: {', '.join(SCENARIOS)}")
    parser.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--frames", type=int, default=None,
                        help="number of frames (default: the paper's length, "
                             + ", ".join(f"{k} {v}" for k, v in SCENARIOS.items()) + ")")
    parser.add_argument("--size", default="320x240", help="frame size WIDTHxHEIGHT (default 320x240)")
    parser.add_argument("--force", action="store_true", help="re-render even if up to date")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        if args.scenario not in SCENARIOS:
            raise ValueError(f"unknown scenario {args.scenario!r}; choose one of {', '.join(SCENARIOS)}")
        size = parse_size(args.size)
        t0 = time.perf_counter()
        rendered = render_sequence(args.scenario, args.out, seed=args.seed, n_frames=args.frames,
                                   size=size, force=args.force, progress=not args.quiet)
    except (ValueError, OSError) as err:
        print(f"data_synth: error: {err}", file=sys.stderr)
        return 2
    state = f"rendered in {time.perf_counter() - t0:.1f} s" if rendered else "up to date"
    print(f"{args.out}: {args.scenario} seed {args.seed}: {state}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The README's headline results, computed from a built book: ``make readme`` (after ``make book``).

Reads every per-video ``results.json`` of ``_build/results/``, draws Table 1 as bars into
``docs/headline.png`` (:func:`replicate.figures.overlap_scores`) and rewrites the table between
the README's ``headline`` markers. Both are written atomically; nothing in them is typed in.

    python docs/headline.py [--results _build/results] [--readme README.md] [--figure docs/headline.png]
"""

from __future__ import annotations

import argparse
import io
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The book's videos in Table 1's order.
VIDEOS = ("no", "expressions", "dialog", "cap12_edit", "cap13_edit2")
BEGIN = "<!-- headline: written by `make readme` from the built book; edits here are overwritten -->"
END = "<!-- /headline -->"


def _estimate(score) -> str:
    """``0.724 ± 0.004``; a standard error under 0.0005 as ``< 0.001`` rather than a zero."""
    return f"{score.mean:.3f} ± {score.se:.3f}" if score.se >= 5e-4 else f"{score.mean:.3f} ± < 0.001"


def headline_table(evaluations: dict) -> str:
    """A Markdown table: per video, ours and AR(2) held out (mean ± standard error), the verdicts on
    the claims, and in how many of position and speed ours is conclusively ahead of each stronger
    baseline held out."""
    from replicate.book import markdown_table
    from replicate.findings import CLAIMS, combine

    rows = []
    for name, ev in evaluations.items():
        cells = []
        for kind in ("position", "speed"):
            ours, ar2 = ev.score("heldout", "ours", kind), ev.score("heldout", "ar2", kind)
            cells.append("–" if ours is None or ar2 is None else f"{_estimate(ours)} vs {_estimate(ar2)}")
        verdicts = ev.verdicts()
        counts = combine([v for k, v in verdicts.items() if k in CLAIMS])
        beyond = []
        for g in ("var", "textures"):
            held = [verdicts[k] for k in (f"ours_over_{g}_heldout_{kind}" for kind in ("position", "speed")) if k in verdicts]
            beyond.append(f"{held.count('holds')} of {len(held)}" if held else "–")
        rows.append([f"{ev.label} `{name}`", f"{ev.frames}", *cells,
                     f"{counts['holds']} hold, {counts['fails']} fail, {counts['inconclusive']} inconclusive", *beyond])
    return markdown_table(rows, ["video", "frames", "held out, position: ours vs AR(2)", "speed: ours vs AR(2)",
                                 "claims", "ours ahead of VAR(p), held out", "… of video textures"])


def main(argv=None) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from replicate.io import write_bytes_atomic, write_text_atomic
    from replicate.figures import overlap_scores
    from replicate.results import Evaluation

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", type=Path, default=ROOT / "_build" / "results")
    p.add_argument("--readme", type=Path, default=ROOT / "README.md")
    p.add_argument("--figure", type=Path, default=ROOT / "docs" / "headline.png")
    args = p.parse_args(argv)
    found = {v: args.results / v / "results.json" for v in VIDEOS if (args.results / v / "results.json").is_file()}
    if not found:
        print(f"headline: no results in {args.results}: run `make book` first", file=sys.stderr)
        return 2
    evaluations = {v: Evaluation.from_json(path) for v, path in found.items()}
    fig = overlap_scores({ev.label: ev for ev in evaluations.values()})
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    write_bytes_atomic(args.figure, buf.getvalue())
    readme = args.readme.read_text()
    block = f"{BEGIN}\n{headline_table(evaluations)}\n{END}"
    if BEGIN not in readme or END not in readme:
        print(f"headline: {args.readme} has no headline markers", file=sys.stderr)
        return 2
    write_text_atomic(args.readme, re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: block, readme,
                                          flags=re.S))
    print(f"headline: {args.figure} and {args.readme} from {len(found)} videos")
    return 0


if __name__ == "__main__":
    sys.exit(main())

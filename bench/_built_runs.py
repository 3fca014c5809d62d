"""What the benches timing the last ``make book``'s runs share: their arguments, the runs, best-of timings.

Each run is ``_build/results/NAME/trajectories.npz``; a video the build lacks gets a row saying so.
"""

import argparse
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The book's videos, in Table 1's order.
VIDEOS = ["no", "expressions", "dialog", "stress", "cap12_edit", "cap13_edit2"]


def arguments(doc: str):
    """``--videos`` (default :data:`VIDEOS`) and ``--repeat`` (default 3), described by ``doc``'s first paragraph."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--videos", nargs="+", default=VIDEOS)
    ap.add_argument("--repeat", type=int, default=3)
    return ap.parse_args()


def runs(videos, n_columns: int):
    """``(name, path)`` of each built run's trajectories; for a missing one, a table row of
    ``n_columns`` saying to run ``make book``."""
    for name in videos:
        path = ROOT / "_build" / "results" / name / "trajectories.npz"
        if path.is_file():
            yield name, path
        else:
            print(f"| {name} | (no {path.relative_to(ROOT)}: run make book) |" + " |" * (n_columns - 2))


def best_of(repeat: int, fn):
    """The shortest of ``repeat`` timings of ``fn()`` (seconds), and its last result."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out

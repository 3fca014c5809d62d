"""The whole book builds strictly (warnings are errors) from short synthetic videos, and its pages
pass the browser check, as `make book` builds it at the paper's sizes."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

from data_synth.generate import render_sequence
from system_tools import needs_chromium

# the whole book, built
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
REAL = ROOT.parent / "shared" / "data" / "real"
SIZES = {"no": 317, "expressions": 400, "dialog": 600, "stress": 800}
#: The real clips' first frames the build runs on (they have 1337 and 765): the build's every stage
#: and page, at a fraction of the cost (dlib's marks on every frame alone took 140 s of CPU here).
REAL_FRAMES = 400
#: The build's parameters beyond the data: every page's every path at a fraction of the book's work.
#: Two seeds a model (the per-video pages draw up to 50 on such short videos) and two of the sweep
#: page's nine settings took the test's build from 459 to 323 busy core-s (each built alone here).
PARAMETERS = {"render_seconds": "4", "basin_frames": "6", "n_seeds": "2",
              "grid": "{n_groups: [auto, 4], n_neighbours: [auto]}"}


def trimmed_real_clips(folder: Path) -> Path:
    """The first :data:`REAL_FRAMES` frames of each real clip in ``../shared``, re-encoded into
    ``folder`` under the clip's own name (the build's ``--real-dir``)."""
    from replicate.video import VideoReader, write_video

    folder.mkdir()
    for clip in REAL.glob("*.mp4"):
        reader = VideoReader(clip)
        write_video(folder / clip.name, reader.read(range(min(REAL_FRAMES, len(reader)))), reader.fps)
    return folder


@needs_chromium          # it reads the browser check's report of the method page's equations
def test_book_builds_strictly(tmp_path):
    data = tmp_path / "data"
    for scenario, n in SIZES.items():
        render_sequence(scenario, data / scenario, seed=1, n_frames=n, progress=False)
        render_sequence(scenario, data / f"{scenario}-take2", seed=2, n_frames=n, progress=False)
    real = ["--real-dir", str(trimmed_real_clips(tmp_path / "real"))] if REAL.is_dir() else []
    r = subprocess.run([sys.executable, str(ROOT / "book" / "build.py"), "--data-dir", str(data), *real,
                        "--output-root", str(tmp_path), *(a for k, v in PARAMETERS.items() for a in ("-p", k, v))],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    html = tmp_path / "_build" / "html" / "book"
    # the method page's equations are typeset by the book's own MathJax, with no request leaving
    # the machine (the browser check fails the build otherwise)
    typeset = re.search(r"book/method\.html: .*?(\d+) of (\d+) equations typeset", r.stderr)
    assert typeset and int(typeset.group(1)) == int(typeset.group(2)) > 10, r.stderr[-2000:]
    assert (tmp_path / "_build" / "html" / "_static" / "mathjax" / "tex-chtml.js").is_file()
    for page in ("method", "synthetic_faces", "appearance_model", "table1", "video_no", "video_expressions",
                 "video_dialog", "video_stress", "real_footage", "video_cap12_edit", "video_cap13_edit2", "interpretations", "sweep"):
        assert (html / f"{page}.html").is_file(), page
    assert "V3: dialog" in (html / "video_dialog.html").read_text()
    assert "S: stress" in (html / "video_stress.html").read_text()
    assert "= 2 settings" in (html / "sweep.html").read_text()          # the grid passed to the sweep page
    assert "frame/s]" not in (html / "video_no.html").read_text()          # no progress bars on the page
    # the real clips (their first REAL_FRAMES frames) run through the same page, annotated by
    # dlib, where ../shared has them
    real = (html / "video_cap13_edit2.html").read_text()
    assert ("R2: cap13_edit2" in real and "Held out" in real) if REAL.is_dir() else "was not found" in real

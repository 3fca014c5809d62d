"""The browser check of the built book catches broken images, broken videos and remote fetches."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "book"))
import check_html  # noqa: E402

from replicate.video import write_video  # noqa: E402
from system_tools import needs_chromium  # noqa: E402

pytestmark = needs_chromium


def page(body):
    return f"<!DOCTYPE html><html><head><title>t</title></head><body>{body}</body></html>"


def test_a_good_page_passes(tmp_path):
    import cv2
    cv2.imwrite(str(tmp_path / "a.png"), np.full((8, 8, 3), 200, np.uint8))
    write_video(tmp_path / "v.mp4", np.zeros((5, 32, 32, 3), np.uint8), fps=25)
    (tmp_path / "index.html").write_text(page('<img src="a.png"><video src="v.mp4" muted></video>'))
    assert check_html.check(tmp_path) == []


def test_problems_are_reported(tmp_path):
    (tmp_path / "index.html").write_text(page(
        '<img src="missing.png"><video src="missing.mp4" muted></video>'
        '<script src="https://cdn.example.invalid/x.js"></script>'))
    problems = "\n".join(check_html.check(tmp_path))
    assert "image did not load: missing.png" in problems
    assert "video did not load" in problems
    assert "fetches <script> https://cdn.example.invalid/x.js" in problems

"""Let tests import their shared helpers (tests/table_run.py); fixtures shared by several test files."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    """A 25 fps H.264 video of 120 frames (4.8 s, 64x48) in which frame i is uniformly grey level 2i."""
    from replicate.video import write_video

    path = tmp_path_factory.mktemp("vid") / "v.mp4"
    write_video(path, np.repeat(np.arange(120, dtype=np.uint8) * 2, 48 * 64 * 3).reshape(120, 48, 64, 3), fps=25)
    return path

"""dlib's annotator: the detector's upsampling is tried in turn, the cheapest first."""

import functools
import importlib.util
from pathlib import Path

import cv2
import numpy as np
import pytest

from replicate.errors import InputError

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
pytestmark = [
    pytest.mark.skipif(importlib.util.find_spec("dlib") is None,
                       reason="dlib is not installed (pip install -r requirements-dlib.txt)"),
    pytest.mark.skipif(not REAL.is_dir(), reason=f"the real videos are not here ({REAL} is absent)"),
]


@pytest.fixture(scope="module")
def frame():
    from replicate.video import VideoReader

    return VideoReader(REAL / "cap13_edit2.mp4").read([0])[0]


@functools.cache
def annotator(upsample=(0, 1)):
    """One annotator per setting (loading dlib's model takes a second)."""
    from replicate.annotate import DlibAnnotator

    return DlibAnnotator(upsample=upsample)


def _iod(points):
    return np.linalg.norm(points[36:42].mean(axis=0) - points[42:48].mean(axis=0))


def test_a_face_found_without_upsampling_is_marked_from_that_detection(frame):
    assert annotator().upsample == (0, 1)
    points = annotator()(frame)
    assert points.shape == (68, 2)
    np.testing.assert_array_equal(points, annotator(0)(frame))
    # one upsampling marks the same face, to about dlib's own frame-to-frame jitter
    assert np.linalg.norm(points - annotator(1)(frame), axis=1).mean() < 0.05 * _iod(points)


def test_a_small_face_is_found_by_the_next_upsampling(frame):
    small = cv2.resize(frame, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)   # a face of ~50 px
    assert annotator(0)(small) is None
    points = annotator()(small)
    np.testing.assert_array_equal(points, annotator(1)(small))
    full = annotator()(frame)
    assert np.linalg.norm(2 * points - full, axis=1).mean() < 0.1 * _iod(full)


def test_no_face_gives_none_and_bad_upsampling_is_refused(frame):
    from replicate.annotate import DlibAnnotator

    assert annotator()(np.full_like(frame, 128)) is None
    for bad in ((), (-1,), (0, -2)):
        with pytest.raises(InputError, match="upsample"):
            DlibAnnotator(upsample=bad)

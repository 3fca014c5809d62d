"""dlib's automatic annotation: the detector's cheap pass first, the finer one when it finds nothing."""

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

    return VideoReader(REAL / "cap13_edit2.mp4").read([300])[0]


def test_the_default_marks_a_large_face_as_the_finer_search_does(frame):
    from replicate.annotate import DlibAnnotator

    fine, default = DlibAnnotator(upsample=1)(frame), DlibAnnotator()(frame)
    assert fine.shape == default.shape == (68, 2)
    assert np.abs(fine - default).mean() < 1.0          # pixels, against a face ~90 pixels wide


def test_the_default_falls_back_to_the_finer_search_for_a_small_face(frame):
    from replicate.annotate import DlibAnnotator

    small = cv2.resize(frame, None, fx=0.45, fy=0.45, interpolation=cv2.INTER_AREA)   # a face ~40 px wide
    assert DlibAnnotator(upsample=0)(small) is None
    points = DlibAnnotator()(small)
    np.testing.assert_allclose(points, DlibAnnotator(upsample=1)(small))
    assert 30 < np.ptp(points[:, 0]) < 60


def test_a_bad_upsample_is_refused():
    from replicate.annotate import DlibAnnotator

    for bad in (-1, 0.5):
        with pytest.raises(InputError, match="upsample"):
            DlibAnnotator(upsample=bad)

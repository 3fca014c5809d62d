"""Table 1 end to end: the per-video notebook on the synthetic videos, against recorded values.

The expected values (tests/expected/table1.json) are regenerated with `make expected`; a change
to them is explained in its commit. The tolerance allows for floating-point differences between
machines only: the runs are seeded and deterministic.
"""

import json

import pytest

from table_run import EXPECTED, table, run

TOLERANCE = 0.01       # on overlaps in [0, 1]; 5% relative on the claims' ratios


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return run(tmp_path_factory.mktemp("table1"))


def test_values_match_the_recorded_expectations(results):
    expected = json.loads(EXPECTED.read_text())
    got = table(results)
    for video, cells in expected.items():
        for key, value in cells.items():
            if key.endswith(("_position", "_speed")):
                assert got[video][key] == pytest.approx(value, abs=TOLERANCE), (video, key)
            else:
                assert got[video][key] == pytest.approx(value, rel=0.05, abs=1e-3), (video, key)


def test_ours_beats_ar2_on_the_structured_videos(results):
    for video in ("no", "expressions"):
        for kind in ("position", "speed"):
            s = results[video]["scores"]
            assert s["ours"][kind]["mu"] > s["ar2"][kind]["mu"], (video, kind)
            assert s["ours"][kind]["p_vs_ar2"] < 0.05, (video, kind)


def test_ours_stays_comparable_on_the_dialog(results):
    s = results["dialog"]["scores"]
    for kind in ("position", "speed"):
        assert s["ours"][kind]["mu"] > s["ar2"][kind]["mu"] - 0.02, kind


def test_without_residuals_the_junctions_jump(results):
    for video, r in results.items():
        assert r["claims"]["jump_ratio_no_residuals"] > r["claims"]["jump_ratio_ours"], video


def test_the_ceiling_is_not_beaten_on_the_long_video(results):
    """On the dialog another take is the ceiling. On V1 (317 frames) our model, which re-draws
    pieces of the one training recording, overlaps it more than an independent take does; the
    book reports this rather than the test hiding it."""
    s = results["dialog"]["scores"]
    for kind in ("position", "speed"):
        assert s["ours"][kind]["mu"] <= s["ceiling"][kind]["mu"] + 0.01, kind


def test_floor_has_no_dynamics(results):
    for video, r in results.items():
        s = r["scores"]
        assert s["iid"]["speed"]["mu"] < min(s["ours"]["speed"]["mu"], s["ar2"]["speed"]["mu"]), video

"""Table 1 end to end: the per-video notebook on the synthetic videos, against recorded values.

The expected values (tests/expected/table1-<kind>.json, one file per kind of machine) are
regenerated with `make expected`, which writes this machine's; a change to them is explained in
its commit. The runs are seeded and deterministic: the same machine gives the same values to the
last bit, and under make's pins (Makefile, replicate.video) so do machines of one kind (a CPU
maker and its widest vector instructions, table_run.cpu_kind). Two kinds can differ: an AMD EPYC
(AVX2 only) and an Intel Xeon with AVX-512 give V1's and V2's values the same but not the
3000-frame dialog's (overlaps differ by up to 0.05; the source is not yet found, and
`make fingerprint` finds the first stage where two machines part). So each kind has its own
file; the tolerance allows for what is left within a kind.
"""

import json

import pytest

from table_run import cpu_kind, expected_file, table, run

TOLERANCE = 0.01       # on overlaps in [0, 1]; 5% relative on the claims' ratios


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return run(tmp_path_factory.mktemp("table1"))


def test_values_match_the_recorded_expectations(results):
    kind = cpu_kind()
    path = expected_file(kind)
    expected = json.loads(path.read_text())
    got = table(results)
    for video, cells in expected.items():
        for key, value in cells.items():
            where = (video, key, f"{kind} against {path.name}")
            if key.endswith(("_position", "_speed")):
                assert got[video][key] == pytest.approx(value, abs=TOLERANCE), where
            else:
                assert got[video][key] == pytest.approx(value, rel=0.05, abs=1e-3), where


def test_ours_beats_ar2_on_the_structured_videos(results):
    """Held out and against the training video, significantly (paired test over pairs, seeds averaged)."""
    for video in ("no", "expressions"):
        for side in ("training", "heldout"):
            for kind in ("position", "speed"):
                s = results[video]["scores"][side]
                assert s["ours"][kind]["mean"] > s["ar2"][kind]["mean"], (video, side, kind)
                assert s["ours"][kind]["p_vs_ar2"] < 0.05, (video, side, kind)


def test_ours_stays_comparable_on_the_dialog(results):
    """Held out: within 0.02 of AR(2) in position, and ahead in speed (both ahead, measured)."""
    s = results["dialog"]["scores"]["heldout"]
    assert s["ours"]["position"]["mean"] > s["ar2"]["position"]["mean"] - 0.02
    assert s["ours"]["speed"]["mean"] > s["ar2"]["speed"]["mean"]


def test_without_residuals_the_junctions_jump(results):
    for video, r in results.items():
        assert r["claims"]["jump_ratio_no_residuals"] > r["claims"]["jump_ratio_ours"], video


def test_ours_does_not_copy_the_short_video(results):
    """On V1 (317 frames) the share of our generated frames that lie on a training frame is at
    most twice the share of an independent take's frames."""
    m = results["no"]["memorisation"]
    assert m["ours"] <= 2 * m["reference"]


def test_floor_has_no_dynamics(results):
    for video, r in results.items():
        s = r["scores"]["training"]
        assert s["iid"]["speed"]["mu"] < min(s["ours"]["speed"]["mu"], s["ar2"]["speed"]["mu"]), video


def test_every_group_the_vlmm_expects_is_visited(results):
    """A generated trajectory as long as the training one leaves out only groups that the VLMM
    itself misses in at least 5% of such label sequences."""
    for video, r in results.items():
        assert r["groups"]["unexpected_unvisited"] == [], video


#: Issue 10's targets for every video: acceleration power above 5 Hz against the training's,
#: junction/within step ratio, per-mode spread of the first six modes against the training's.
JITTER, JUNCTION, DISPERSION = (0.7, 1.3), 1.3, (0.85, 1.15)


def _claim(r, claim):
    c, s = r["claims"], r["scores"]["heldout"]
    if claim == "jitter":
        return JITTER[0] <= c["jitter_ours"] <= JITTER[1]
    if claim == "junction":
        return c["jump_ratio_ours"] <= JUNCTION
    if claim == "dispersion":
        return all(DISPERSION[0] <= x <= DISPERSION[1] for x in r["dispersion"]["ours"])
    return s["ours"]["position"]["mean"] >= s["ours_no_residuals"]["position"]["mean"]


@pytest.mark.parametrize("video", ["no", "expressions", "dialog"])
@pytest.mark.parametrize("claim", ["jitter", "junction", "dispersion", "residual position"])
def test_issue_10_targets(results, video, claim):
    """Smooth junctions that shake no more than the data, spread as the data, and cost no position."""
    assert _claim(results[video], claim), (video, claim)

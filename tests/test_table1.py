"""Table 1 end to end: the per-video notebook on the synthetic videos, against the recorded table.

One recorded table serves every machine (tests/expected/table1.json, written by `make expected`;
a change to it is explained in its commit). It holds each cell's mean over seeds, standard error
and number of seeds, and its spread over an ensemble of last-bit perturbations (tests/table_run.py),
so a cell is checked in standard errors (:func:`replicate.findings.deviations`), not to the last
bit: the tracker and the segmentation amplify last-bit differences, and two CPUs part by more than
any fixed tolerance that would still catch a wrong implementation.

The tolerance is :data:`replicate.findings.Z_TOLERANCE` = 4 standard errors of the difference,
``sqrt(se_recorded² + se_now² + 2·spread²)``: a Gaussian difference exceeds it with probability
6.3e-5, so over the table's ~200 cells a machine whose numbers differ only by chance fails with
probability about 1%, while a broken stage moves the cells it feeds by tens of standard errors.
The claims are checked as verdicts across machines, each margin's error including its recorded
spread over the same ensemble (:func:`replicate.findings.across_machines`): none that is
conclusive both in the recorded table and now may differ, and the paper's own claims on V1 and V2
must hold conclusively.
"""

import json

import pytest

from table_run import EXPECTED, VIDEOS, run, table, verdicts
from replicate.findings import PAPER_CLAIMS, Z_TOLERANCE, across_machines, deviations

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return run(tmp_path_factory.mktemp("table1"))


@pytest.fixture(scope="module")
def recorded():
    return json.loads(EXPECTED.read_text())


def test_every_cell_lies_within_its_standard_errors(results, recorded, capsys):
    """Every cell of every video, including cells the recorded table lacks (which fail)."""
    got = table(results)
    assert set(got) == set(recorded["cells"]) == {s for s, _, _ in VIDEOS}
    worst, bad = [], []
    for video in got:
        devs = deviations(recorded["cells"][video], got[video])
        worst.append(max(devs, key=lambda d: d.z))
        bad += [(video, d) for d in devs if not d.ok]
    with capsys.disabled():
        print("\n[table1] largest standardized deviation:", ", ".join(f"{v}: {d.cell} {d.z:.2f}" for (v, _, _), d in zip(VIDEOS, worst)))
    assert not bad, "\n".join(f"{v} {d.cell}: recorded {d.recorded}, now {d.now}, {d.z:.1f} > {Z_TOLERANCE} standard errors"
                              for v, d in bad)


def test_no_conclusive_verdict_differs_from_the_recorded_one(results, recorded):
    """Verdicts across machines: each margin's error includes its recorded spread over the ensemble."""
    now = verdicts(results)
    for video, claims in recorded["verdicts"].items():
        assert set(now[video]) == set(claims), video
        for claim, was in claims.items():
            got = across_machines(now[video][claim], was["spread"])
            if "inconclusive" not in (got, was["across_machines"]):
                assert got == was["across_machines"], (video, claim, str(now[video][claim]), was)


@pytest.mark.parametrize("video", ["no", "expressions"])
def test_the_papers_claims_hold_conclusively_on_the_structured_videos(results, recorded, video):
    """Ours ahead of AR(2) against the training video, and jumps without residuals, across machines."""
    now = verdicts(results)[video]
    for claim in PAPER_CLAIMS:
        spread = recorded["verdicts"][video][claim]["spread"]
        assert across_machines(now[claim], spread) == "holds", (video, claim, str(now[claim]), spread)


def test_every_group_the_vlmm_expects_is_visited(results):
    """A generated trajectory as long as the training one leaves out only groups that the VLMM
    itself misses in at least 5% of such label sequences."""
    for video, r in results.items():
        assert r.groups["unexpected_unvisited"] == [], video

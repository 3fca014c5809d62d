"""Estimates, verdicts and the recorded-table tolerance (replicate.findings), on their own."""

import numpy as np
import pytest

from replicate import measures
from replicate.findings import (Estimate, Z_TOLERANCE, Z_VERDICT, cells, deviations, findings, verdict)


def _recorded(mean, se, n=20, spread=0.0):
    return {"mean": mean, "se": se, "n": n, "spread": spread}


def test_a_cell_moved_by_one_standard_error_passes_and_by_six_fails():
    se = 0.01
    rec = {"a": _recorded(0.5, se), "b": _recorded(0.5, se)}
    # the difference's standard error is sqrt(2)·se: move by 1 and by 6 of those
    now = {"a": Estimate(0.5 + np.sqrt(2) * se, se, 20), "b": Estimate(0.5 + 6 * np.sqrt(2) * se, se, 20)}
    got = {d.cell: d for d in deviations(rec, now)}
    assert got["a"].ok and got["a"].z == pytest.approx(1)
    assert not got["b"].ok and got["b"].z == pytest.approx(6)
    assert got["a"].tolerance == pytest.approx(Z_TOLERANCE * np.sqrt(2) * se)
    assert not deviations(rec, now, z=0.5)[0].ok                        # the factor given is the one applied


def test_the_ensemble_spread_widens_the_tolerance_of_a_cell_no_seed_moves():
    rec = {"ratio": _recorded(1.4, 0.0, n=1, spread=0.1)}
    assert deviations(rec, {"ratio": Estimate(1.6, 0.0, 1)})[0].ok               # 1.4 spreads of √2·0.1
    assert not deviations(rec, {"ratio": Estimate(2.1, 0.0, 1)})[0].ok
    exact = {"x": _recorded(0.25, 0.0, n=1)}
    assert deviations(exact, {"x": Estimate(0.25, 0.0, 1)})[0].ok
    assert not deviations(exact, {"x": Estimate(0.2501, 0.0, 1)})[0].ok


def test_a_cell_on_one_side_only_fails():
    got = {d.cell: d for d in deviations({"old": _recorded(1, 0.1)}, {"new": Estimate(1, 0.1, 5)})}
    assert not got["old"].ok and got["old"].now is None
    assert not got["new"].ok and got["new"].recorded is None


def test_a_margin_within_two_standard_errors_is_inconclusive():
    assert verdict(0.019, 0.01) == "inconclusive" and verdict(-0.019, 0.01) == "inconclusive"
    assert verdict(0.021, 0.01) == "holds" and verdict(-0.021, 0.01) == "fails"
    assert verdict(0.0, 0.0) == "inconclusive" and verdict(1e-12, 0.0) == "holds"
    assert verdict(0.0, 0.0, strict=False) == "holds" and verdict(0.0, 0.01, strict=False) == "inconclusive"
    assert Z_VERDICT == 2


def test_an_estimate_is_the_mean_and_its_standard_error():
    e = Estimate.of([1.0, 2.0, 3.0, 4.0])
    assert e.mean == 2.5 and e.n == 4 and e.se == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)
    assert Estimate.of([3.0]) == Estimate(3.0, 0.0, 1)


def test_the_pooled_dispersions_error_is_the_jackknife_over_seeds():
    rng = np.random.default_rng(0)
    training = rng.standard_normal((500, 3))
    parts = [rng.standard_normal((300, 3)) * s for s in (0.8, 1.0, 1.1, 1.3, 0.9)]
    loo = np.array([measures.dispersion(np.concatenate(parts[:i] + parts[i + 1:]), training) for i in range(5)])
    brute = np.sqrt(4 / 5 * ((loo - loo.mean(axis=0)) ** 2).sum(axis=0))
    np.testing.assert_allclose(measures.dispersion_se(parts, training), brute, rtol=1e-9)
    assert np.all(measures.dispersion_se(parts[:1], training) == 0)


def _results(ours, ar2, no_res, *, jump_ours=(1.0, 1.1), jump_no=(3.0, 3.2), jitter=(1.0, 1.02), spread=None):
    """A results dict of two seeds, as far as the findings read it."""
    side = lambda: {m: {k: {"mu_seeds": list(v)} for k in ("position", "speed")}
                    for m, v in (("ours", ours), ("ar2", ar2), ("ours_no_residuals", no_res), ("iid", (0.1, 0.1)))}
    spread = spread or [1.0] * 6
    return {"scores": {"training": side(), "heldout": side()}, "params": {"n_seeds": 2},
            "claims": {"jump_ratio_ours": np.mean(jump_ours), "jump_ratio_no_residuals": np.mean(jump_no),
                       "jitter_ours": np.mean(jitter), "jump_ratio_training": 1.2},
            "per_seed": {"jump_ratio_ours": list(jump_ours), "jump_ratio_no_residuals": list(jump_no),
                         "jitter_ours": list(jitter), "memorisation_ours": [0.01, 0.01]},
            "memorisation": {"ours": 0.01, "reference": 0.02},
            "dispersion": {"ours": spread}, "dispersion_se": {"ours": [0.01] * 6}}


def test_findings_pair_the_seeds_and_read_bands_mode_by_mode():
    # ours leads AR(2) by 0.01 with per-seed differences 0.009 and 0.011: se 0.001, holds
    f = findings(_results(ours=(0.809, 0.811), ar2=(0.8, 0.8), no_res=(0.81, 0.81)))
    assert f["ahead_training_position"].verdict == "holds"
    assert f["ahead_training_position"].margin == pytest.approx(0.01)
    assert f["ahead_training_position"].se == pytest.approx(0.001)
    assert f["comparable_heldout_position"].margin == pytest.approx(0.03)
    assert f["corrections_heldout_speed"].verdict == "inconclusive"
    assert f["jumps_without_residuals"].margin == pytest.approx(2.05)
    assert f["junction"].margin == pytest.approx(0.25) and f["no_copying"].margin == pytest.approx(0.03)
    assert f["jitter"].verdict == "holds" and f["floor_speed"].verdict == "holds"
    low = findings(_results((0.8, 0.8), (0.8, 0.8), (0.8, 0.8), spread=[1.0, 0.86, 1.0, 0.7, 1.0, 1.0]))["spread"]
    assert (low.verdict, low.detail) == ("fails", "mode 4") and low.margin == pytest.approx(-0.15)
    near = findings(_results((0.8, 0.8), (0.8, 0.8), (0.8, 0.8), spread=[1.0, 0.86, 1.0, 1.0, 1.0, 1.0]))["spread"]
    assert (near.verdict, near.detail) == ("inconclusive", "mode 2")


def test_cells_give_data_only_measures_no_seed_error():
    c = cells(_results((0.8, 0.9), (0.7, 0.7), (0.8, 0.8)))
    assert c["training_ours_position"] == Estimate.of([0.8, 0.9])
    assert c["jump_ratio_training"] == Estimate(1.2, 0.0, 1)
    assert c["memorisation_reference"].se == 0 and c["dispersion_ours_mode1"] == Estimate(1.0, 0.01, 2)


def test_bands_are_closed_ranges():
    at_bounds = _results((0.8, 0.8), (0.8, 0.8), (0.8, 0.8), jump_ours=(1.3, 1.3), jitter=(0.7, 0.7),
                         spread=[0.85, 1.0, 1.15, 1.0, 1.0, 1.0])
    at_bounds["dispersion_se"]["ours"] = [0.0] * 6
    f = findings(at_bounds)
    assert f["jitter"].verdict == f["junction"].verdict == f["spread"].verdict == "holds"
    assert f["corrections_heldout_position"].verdict == "holds"          # no cost at all
    assert f["ahead_training_position"].verdict == "inconclusive"         # level is not ahead


def test_across_machines_adds_the_margins_spread_to_its_error():
    from replicate.findings import Finding, across_machines

    f = Finding("ahead_training_position", 0.03, 0.01, "holds")
    assert across_machines(f, 0.0) == "holds"
    assert across_machines(f, 0.02) == "inconclusive"                 # 0.03 < 2·sqrt(0.01² + 0.02²)
    assert across_machines(Finding("junction", 0.0, 0.0, "holds"), 0.0) == "holds"   # a bound admits equality


def test_comparisons_beyond_the_paper_pair_the_seeds_and_need_both_generators():
    from replicate.findings import CLAIMS, COMPARISONS

    r = _results(ours=(0.81, 0.83), ar2=(0.8, 0.8), no_res=(0.8, 0.8))
    for side in ("training", "heldout"):
        for m, v in (("var", (0.79, 0.80)), ("textures", (0.90, 0.91))):
            r["scores"][side][m] = {k: {"mu_seeds": list(v)} for k in ("position", "speed")}
    r["memorisation"]["textures"], r["per_seed"]["memorisation_textures"] = 0.95, [0.94, 0.96]
    f = findings(r)
    assert f["ours_over_var_heldout_speed"].margin == pytest.approx(0.025)
    assert f["ours_over_var_heldout_speed"].se == pytest.approx(0.005)        # differences 0.02 and 0.03
    assert f["ours_over_textures_training_position"].verdict == "fails"
    assert f["var_over_ar2_training_position"].margin == pytest.approx(-0.005)
    assert f["textures_copy"].margin == pytest.approx(0.95 - 2 * 0.02) and f["textures_copy"].verdict == "holds"
    assert set(f) == set(CLAIMS) | set(COMPARISONS)
    alone = findings(_results((0.8, 0.8), (0.8, 0.8), (0.8, 0.8)))       # neither VAR nor textures scored
    assert not set(alone) & set(COMPARISONS)

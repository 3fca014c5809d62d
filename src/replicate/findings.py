"""Table 1 and the claims as statistical statements: estimates with standard errors, verdicts with margins.

Every number of a per-video results dict (:func:`replicate.evaluation.evaluate`) that depends on
the generation seeds is an estimate: its mean over the seeds, the standard error of that mean,
and the number of seeds (:func:`cells`). Every claim is a margin, the distance of an estimate from
its threshold in the direction the claim asserts, with the standard error of that margin; it
*holds* when the margin exceeds :data:`Z_VERDICT` standard errors, *fails* when it is below minus
that, and is *inconclusive* in between (:func:`findings`). :func:`deviations` compares two tables of
estimates, cell by cell, in standard errors: how a table recorded on one machine is checked on
another.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .generators import TITLES
from .measures import HIGH_FREQUENCY_BOUNDS, Z_VERDICT, verdict

__all__ = ["Estimate", "Finding", "Deviation", "cells", "findings", "verdict", "across_machines", "deviations", "combine",
           "Z_VERDICT", "Z_TOLERANCE", "CLAIMS", "COMPARISONS", "COMPARED", "PAPER_CLAIMS", "PAPER_CLAIMS_DIALOG", "STRICT", "BOUNDS", "COMPARABLE"]

#: A recorded cell and a new one may part by this many standard errors of their difference
#: (:func:`deviations`): for a Gaussian difference, |z| > 4 has probability 6.3e-5, so over the
#: ~200 cells of the three videos' table the chance that any fails by chance alone is about 1%,
#: while a wrong implementation moves the cells it touches by tens of standard errors.
Z_TOLERANCE = 4.0
#: Bounds on our generated trajectories (closed ranges): acceleration power above 5 Hz against
#: the training's (``jitter``), the junction/within step ratio (``junction``), and the spread of
#: each of the first six modes against the training's (``spread``).
BOUNDS = {"jitter": HIGH_FREQUENCY_BOUNDS, "junction": (0.0, 1.3), "spread": (0.85, 1.15)}
#: "Comparable" to AR(2) (the paper's claim on the dialog): a mean overlap at most this much lower.
COMPARABLE = 0.02

#: Every claim, by key: what it asserts.
CLAIMS = {
    "ahead_training_position": "ours ahead of AR(2) in position, against the training video",
    "ahead_training_speed": "ours ahead of AR(2) in speed, against the training video",
    "ahead_heldout_position": "ours ahead of AR(2) in position, held out",
    "ahead_heldout_speed": "ours ahead of AR(2) in speed, held out",
    "comparable_training_position": f"ours within {COMPARABLE} of AR(2) in position, against the training video",
    "comparable_heldout_position": f"ours within {COMPARABLE} of AR(2) in position, held out",
    "corrections_heldout_position": "the junction and residual corrections cost no held-out position overlap",
    "corrections_heldout_speed": "the junction and residual corrections cost no held-out speed overlap",
    "jumps_without_residuals": "without the corrections the junctions jump more than with them",
    "junction": f"junction/within step ratio at most {BOUNDS['junction'][1]}",
    "jitter": f"acceleration power above 5 Hz {BOUNDS['jitter'][0]}–{BOUNDS['jitter'][1]} times the training's",
    "spread": f"spread of modes 1–6 {BOUNDS['spread'][0]}–{BOUNDS['spread'][1]} times the training's",
    "no_copying": "at most twice as many generated frames on a training frame as the held-out data have",
    "floor_speed": "the i.i.d. floor scores below ours and AR(2) in speed, against the training video",
}
_SIDE_TEXT = {"training": "against the training video", "heldout": "held out"}
#: The generators compared beyond the paper, ``(a, b)``: is ``a`` ahead of ``b``? Ours against the
#: best linear model a criterion finds and against copying the recording, and whether that linear
#: model is better than the paper's AR(2) at all.
COMPARED = (("ours", "var"), ("ours", "textures"), ("var", "ar2"))
#: The comparisons beyond the paper (its claims are :data:`CLAIMS`), by key: what each asserts.
COMPARISONS = {
    **{f"{a}_over_{b}_{side}_{kind}": f"{TITLES[a]} ahead of {TITLES[b]} in {kind}, {text}"
       for a, b in COMPARED for side, text in _SIDE_TEXT.items() for kind in ("position", "speed")},
    "textures_copy": "video textures put more than twice as many generated frames on a training frame as the held-out data have",
}
#: Claims that one value is ahead of another; the others admit equality.
STRICT = ("ahead_training_position", "ahead_training_speed", "ahead_heldout_position", "ahead_heldout_speed",
          "jumps_without_residuals", "floor_speed", *COMPARISONS)
#: The paper's own claims (section 5.2) on the structured videos (V1, V2): significantly better
#: than AR(2) against the training video, and jumps without the residuals.
PAPER_CLAIMS = ("ahead_training_position", "ahead_training_speed", "jumps_without_residuals")
#: The paper's claims on the unstructured dialog (V3): comparable to AR(2), and jumps without the residuals.
PAPER_CLAIMS_DIALOG = ("comparable_training_position", "jumps_without_residuals")


@dataclass(frozen=True)
class Estimate:
    """A mean over ``n`` seeds and its standard error (0 for a value no seed changes, ``n`` 1)."""

    mean: float
    se: float
    n: int

    @classmethod
    def of(cls, values) -> "Estimate":
        """The mean of per-seed ``values`` ``(n,)`` and its standard error."""
        v = np.asarray(values, float)
        return cls(float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else 0.0, len(v))


@dataclass(frozen=True)
class Finding:
    """A claim's verdict: ``margin`` (positive where it holds) and its standard error ``se``.

    ``detail`` names the part of a many-part claim that decided it (a mode of the spread, a side
    of a band, a generator).
    """

    claim: str
    margin: float
    se: float
    verdict: str
    detail: str = ""

    def to_dict(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        return f"{self.verdict} ({self.margin:+.3f} ± {self.se:.3f}{', ' + self.detail if self.detail else ''})"


def across_machines(finding: Finding, spread: float, z: float = Z_VERDICT) -> str:
    """The verdict on ``finding`` with the margin's ``spread`` over machines added to its error.

    A margin moves from one machine to another by more than its seeds say: the tracker and the
    segmentation amplify last-bit differences into another trajectory. ``spread`` is the margin's
    standard deviation over an ensemble of such runs; the verdict uses ``sqrt(se² + spread²)``.
    """
    return verdict(finding.margin, float(np.hypot(finding.se, spread)), z, strict=finding.claim in STRICT)


def _score_cells(scores: dict) -> dict[str, Estimate]:
    out = {}
    for side, table in scores.items():
        for model, kinds in table.items():
            for kind, s in kinds.items():
                out[f"{side}_{model}_{kind}"] = Estimate.of(s["mu_seeds"])
    return out


def cells(results: dict) -> dict[str, Estimate]:
    """Every cell of one video's row of Table 1 and of its claims' measures, as estimates.

    Parameters
    ----------
    results : dict
        A ``results.json`` dict (:func:`replicate.evaluation.evaluate`).

    Returns
    -------
    dict
        ``{side}_{model}_{kind}`` for the overlaps (the mean over seeds of each seed's mean over
        pairs); the claim measures (``jump_ratio_ours``, ``jitter_ours``, …), ``memorisation_*``
        and ``dispersion_{generator}_mode{i}`` over the seeds; the data's own measures
        (``jump_ratio_training``, ``jitter_reference``, ``swings_training``,
        ``memorisation_reference``, ``dispersion_piece_weighted_mode{i}``,
        ``dispersion_reference_mode{i}``, the second take's and the replay's overlaps) with
        ``se`` 0: they move only with the trajectory and its segmentation.
    """
    out = _score_cells(results["scores"])
    seeds = results["per_seed"]
    for k, v in results["claims"].items():
        out[k] = Estimate.of(seeds[k]) if k in seeds else Estimate(float(v), 0.0, 1)
    for k, v in results["memorisation"].items():
        key = f"memorisation_{k}"
        out[key] = Estimate.of(seeds[key]) if key in seeds else Estimate(float(v), 0.0, 1)
    n = results["params"]["n_seeds"]
    for m, values in results["dispersion"].items():
        se = results["dispersion_se"].get(m)
        for i, v in enumerate(values):
            out[f"dispersion_{m}_mode{i + 1}"] = Estimate(float(v), float(se[i]), n) if se is not None else Estimate(float(v), 0.0, 1)
    return out


def _paired(results: dict, side: str, kind: str, a: str, b: str, offset: float = 0.0) -> tuple[float, float] | None:
    """Margin and standard error of ``a - b + offset`` over seeds (the same seed index paired)."""
    s = results["scores"][side]
    if a not in s or b not in s:
        return None
    d = np.asarray(s[a][kind]["mu_seeds"]) - np.asarray(s[b][kind]["mu_seeds"]) + offset
    e = Estimate.of(d)
    return e.mean, e.se


def _band(values, ses, bounds: tuple[float, float], names: list[str], z: float) -> tuple[float, float, str, str]:
    """Every value inside a closed band: each part's margin is its distance to the nearer bound.

    Fails where any part fails; holds where every part holds; the part reported is the failing
    one of largest shortfall, else the least conclusive (lowest margin in standard errors)."""
    lo, hi = bounds
    values, ses = np.atleast_1d(np.asarray(values, float)), np.atleast_1d(np.asarray(ses, float))
    margins = np.minimum(values - lo, hi - values)
    verdicts = [verdict(m, s, z, strict=False) for m, s in zip(margins, ses)]
    if "fails" in verdicts:
        i = int(np.argmin(np.where(np.array(verdicts) == "fails", margins, np.inf)))
        overall = "fails"
    else:
        # without error a part is as conclusive as can be, in its margin's direction
        zs = np.where(ses > 0, margins / np.where(ses > 0, ses, 1), np.where(margins < 0, -np.inf, np.inf))
        i = int(np.argmin(zs))
        overall = "holds" if all(v == "holds" for v in verdicts) else "inconclusive"
    return float(margins[i]), float(ses[i]), overall, names[i]


def findings(results: dict, z: float = Z_VERDICT) -> dict[str, Finding]:
    """The verdict on every claim of :data:`CLAIMS` and every comparison of :data:`COMPARISONS`
    that one video's results allow.

    Comparisons of two generators pair the seeds (the same seed index), so the margin's standard
    error is that of the per-seed differences. A claim needs AR(2) where it names it: without an
    AR(2) fit (unstable on a split) those claims are absent, and so for every generator.

    Parameters
    ----------
    results : dict
        A ``results.json`` dict (:func:`replicate.evaluation.evaluate`).
    z : float
        Standard errors a conclusive margin must exceed.

    Returns
    -------
    dict
        Claim key to :class:`Finding`, in the order of :data:`CLAIMS`, then :data:`COMPARISONS`.
    """
    c = cells(results)
    out: dict[str, tuple] = {}
    for side in ("training", "heldout"):
        for kind in ("position", "speed"):
            out[f"ahead_{side}_{kind}"] = _paired(results, side, kind, "ours", "ar2")
        out[f"comparable_{side}_position"] = _paired(results, side, "position", "ours", "ar2", COMPARABLE)
    for kind in ("position", "speed"):
        out[f"corrections_heldout_{kind}"] = _paired(results, "heldout", kind, "ours", "ours_no_residuals")
    seeds = results["per_seed"]
    jump = Estimate.of(np.asarray(seeds["jump_ratio_no_residuals"]) - np.asarray(seeds["jump_ratio_ours"]))
    out["jumps_without_residuals"] = (jump.mean, jump.se)
    j = c["jump_ratio_ours"]
    out["junction"] = (BOUNDS["junction"][1] - j.mean, j.se)
    copy, ref = c["memorisation_ours"], c["memorisation_reference"]
    out["no_copying"] = (2 * ref.mean - copy.mean, copy.se)
    floors = [_paired(results, "training", "speed", m, "iid") for m in ("ours", "ar2")]
    floors = [f for f in floors if f is not None]
    out["floor_speed"] = min(floors) if floors else None
    for a, b in COMPARED:
        for side in ("training", "heldout"):
            for kind in ("position", "speed"):
                out[f"{a}_over_{b}_{side}_{kind}"] = _paired(results, side, kind, a, b)
    if "memorisation_textures" in c:
        out["textures_copy"] = (c["memorisation_textures"].mean - 2 * ref.mean, c["memorisation_textures"].se)
    result = {}
    for key in [*CLAIMS, *COMPARISONS]:
        if key == "jitter":
            margin, se, v, detail = _band(c["jitter_ours"].mean, c["jitter_ours"].se, BOUNDS["jitter"], [""], z)
        elif key == "spread":
            modes = [c[f"dispersion_ours_mode{i + 1}"] for i in range(len(results["dispersion"]["ours"]))]
            margin, se, v, detail = _band([e.mean for e in modes], [e.se for e in modes], BOUNDS["spread"],
                                          [f"mode {i + 1}" for i in range(len(modes))], z)
        elif out.get(key) is None:
            continue
        else:
            (margin, se), detail = out[key], ""
            v = verdict(margin, se, z, strict=key in STRICT)
        result[key] = Finding(key, float(margin), float(se), v, detail)
    return result


def combine(counts: list[str]) -> dict[str, int]:
    """How many of ``counts`` (verdict strings) hold, fail and are inconclusive."""
    return {v: sum(c == v for c in counts) for v in ("holds", "fails", "inconclusive")}


@dataclass(frozen=True)
class Deviation:
    """One cell of a recorded table against a new one: ``z`` standard errors apart (None: absent),
    where at most ``limit`` pass, ``tolerance`` in the cell's own units."""

    cell: str
    recorded: float | None
    now: float | None
    z: float
    limit: float
    tolerance: float

    @property
    def ok(self) -> bool:
        return self.recorded is not None and self.now is not None and self.z <= self.limit


def deviations(recorded: dict[str, dict], now: dict[str, Estimate], z: float = Z_TOLERANCE) -> list[Deviation]:
    """Every cell of ``recorded`` and of ``now``, the two compared in standard errors.

    The standard error of a difference is ``sqrt(se_recorded² + se_now² + 2·spread²)``:
    ``spread`` is the recorded cell's standard deviation over an ensemble of whole runs whose
    arithmetic differs in its last bits (other instruction sets and thread counts), which stands
    for what another machine changes: the tracker and the segmentation amplify such differences,
    and move even the cells no seed moves. The recorded run and the new one each draw from it,
    hence twice its variance. A cell with no error at all must match to 1e-9.

    Parameters
    ----------
    recorded : dict
        Cell name to ``{"mean", "se", "n", "spread"}``.
    now : dict
        Cell name to :class:`Estimate`.
    z : float
        The factor a cell may deviate by.

    Returns
    -------
    list of Deviation
        Sorted by cell; a cell present on one side only has ``z`` infinite.
    """
    out = []
    for cell in sorted(set(recorded) | set(now)):
        r, n = recorded.get(cell), now.get(cell)
        if r is None or n is None:
            out.append(Deviation(cell, None if r is None else r["mean"], None if n is None else n.mean, np.inf, z, 0.0))
            continue
        scale = np.sqrt(r["se"] ** 2 + n.se ** 2 + 2 * r.get("spread", 0.0) ** 2)
        diff = abs(n.mean - r["mean"])
        if scale == 0:
            scale = 1e-9 * max(1.0, abs(r["mean"])) / z
        out.append(Deviation(cell, r["mean"], n.mean, float(diff / scale), z, float(z * scale)))
    return out

"""The results of one video's evaluation as an object: tables, verdicts, JSON.

:class:`Evaluation` wraps the ``results.json`` schema of :func:`replicate.evaluation.evaluate`
(statsmodels-style: the estimator returns it, every reader asks it), so that the per-video page,
Table 1, the real-footage page, the sweep's tables and the command line read the same names
instead of string paths into nested dicts.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from . import findings as _findings
from .errors import InputError
from .io import to_json, write_text_atomic

__all__ = ["Evaluation", "Score", "RUN_KEYS", "SIDES"]

#: What a run records beside its evaluation: where it came from and how long it took. They take
#: no part in :meth:`Evaluation.__eq__` (two runs of the same trajectory and settings are equal
#: wherever their video lies and however long they took).
RUN_KEYS = ("video", "name", "label", "setting", "tracking", "timings")
#: The two sides every generator is scored on: against its training trajectory, and held out.
SIDES = ("training", "heldout")
#: Keys every evaluation has (:func:`replicate.evaluation.assemble`).
_REQUIRED = ("frames", "fps", "d", "params", "heldout", "scores", "claims", "memorisation", "dispersion",
             "dispersion_se", "per_seed", "groups", "baselines", "left_out", "segmentation", "findings")


@dataclass(frozen=True)
class Score:
    """One generator's overlap of one kind on one side.

    Attributes
    ----------
    mu, sigma : float
        The first seed's mean over dimension pairs and its standard error (the paper's ``µ ± σ``).
    mean, se : float
        The mean of ``mu`` over the seeds and its standard error (what the verdicts use).
    n : int
        Seeds.
    p_vs_ar2 : float or None
        For ours: the one-sided paired test against AR(2) over the pairs.
    """

    mu: float
    sigma: float
    mean: float
    se: float
    n: int
    p_vs_ar2: float | None = None

    def __str__(self) -> str:
        return f"{self.mu:.3f} ± {self.sigma:.3f}" + (f" ({self.mean:.3f} ± {self.se:.3f})" if self.n > 1 else "")


class Evaluation:
    """One video's evaluation: every generator scored over seeds, the claims' measures and verdicts.

    Parameters
    ----------
    data : dict
        The ``results.json`` schema (:func:`replicate.evaluation.evaluate`), with or without the
        run's :data:`RUN_KEYS`. It is kept as its JSON form, so that an evaluation computed and
        one read back from its file are equal.

    Attributes
    ----------
    data : dict
    frames, fps, d, params, heldout, claims, memorisation, dispersion, groups, baselines, left_out, segmentation : dict or number
        The schema's entries of those names.
    """

    def __init__(self, data: dict):
        self.data = json.loads(to_json(data, indent=None))
        missing = [k for k in _REQUIRED if k not in self.data]
        if missing:
            raise InputError(f"not an evaluation: no {', '.join(missing)}")

    def __getattr__(self, name):
        if name in _REQUIRED or name in RUN_KEYS:
            try:
                return self.__dict__["data"][name]
            except KeyError:
                raise AttributeError(f"this evaluation has no {name!r}") from None
        raise AttributeError(name)

    # --- files -------------------------------------------------------------------------------
    @classmethod
    def from_json(cls, source) -> "Evaluation":
        """Read a ``results.json`` (a path, or its text); :class:`InputError` naming it if it is not one."""
        if isinstance(source, (str, os.PathLike)) and not str(source).lstrip().startswith("{"):
            path = Path(source)
            try:
                text = path.read_text()
            except OSError as err:
                raise InputError(f"{path}: {err.strerror or err}") from None
        else:
            path, text = "results", str(source)
        try:
            return cls(json.loads(text))
        except (json.JSONDecodeError, InputError, TypeError) as err:
            raise InputError(f"{path}: not a results.json: {err}") from None

    def to_json(self, path=None, *, indent: int | None = 1) -> str:
        """The JSON text; written atomically to ``path`` when given."""
        text = to_json(self.data, indent=indent)
        if path is not None:
            write_text_atomic(path, text)
        return text

    def with_run(self, **run) -> "Evaluation":
        """The same evaluation with the run's :data:`RUN_KEYS` set (``video``, ``timings``, ...)."""
        unknown = set(run) - set(RUN_KEYS)
        if unknown:
            raise TypeError(f"not a run key: {', '.join(sorted(unknown))}")
        return Evaluation({**self.data, **run})

    def __eq__(self, other) -> bool:
        if not isinstance(other, Evaluation):
            return NotImplemented
        return self.science() == other.science()

    def science(self) -> dict:
        """The evaluation without the run's :data:`RUN_KEYS`: what :meth:`__eq__` compares."""
        return {k: v for k, v in self.data.items() if k not in RUN_KEYS}

    # --- tables --------------------------------------------------------------------------------
    def generators(self, side: str = "training") -> list[str]:
        """The generators (and references: ``take2``, ``replay``) scored on ``side``, in the table's order."""
        return list(self._side(side))

    def _side(self, side: str) -> dict:
        if side not in SIDES:
            raise ValueError(f"side {side!r}: one of {', '.join(SIDES)}")
        return self.data["scores"][side]

    def table(self, side: str = "training") -> dict[str, dict[str, Score]]:
        """``{generator: {"position": Score, "speed": Score}}`` on ``side`` ("training" or "heldout")."""
        out = {}
        for m, kinds in self._side(side).items():
            out[m] = {}
            for kind, s in kinds.items():
                e = _findings.Estimate.of(s["mu_seeds"])
                out[m][kind] = Score(s["mu"], s["sigma"], e.mean, e.se, e.n, s.get("p_vs_ar2"))
        return out

    def score(self, side: str, generator: str, kind: str) -> Score | None:
        """One cell of :meth:`table`, None where the generator was not scored on that side."""
        return self.table(side).get(generator, {}).get(kind)

    def cells(self) -> dict[str, _findings.Estimate]:
        """Every cell as an estimate over the seeds (:func:`replicate.findings.cells`)."""
        return _findings.cells(self.data)

    def findings(self) -> dict[str, _findings.Finding]:
        """Every claim's verdict with its margin (:func:`replicate.findings.findings`)."""
        return {k: _findings.Finding(**f) for k, f in self.data["findings"].items()}

    def verdicts(self) -> dict[str, str]:
        """``{claim: "holds" | "fails" | "inconclusive"}``."""
        return {k: f["verdict"] for k, f in self.data["findings"].items()}

    def summary(self) -> str:
        """The scores on both sides and the verdicts, as text."""
        lines = [f"{self.frames} frames at {self.fps:g} fps, {self.d} parameters; "
                 f"{self.params['n_seeds']} seeds from {self.params['seed']}"]
        for side in SIDES:
            lines.append("against the training video" if side == "training" else
                         f"held out ({self.heldout['kind']}: {self.heldout['train_frames']} frames trained on, "
                         f"{self.heldout['heldout_frames']} scored against)")
            for m, kinds in self.table(side).items():
                lines.append(f"  {m:18s} " + "   ".join(f"{k} {s}" for k, s in kinds.items()))
            if "note" in self.heldout and side == "heldout":
                lines.append(f"  note: {self.heldout['note']}")
        lines.append("baselines as fitted to the training video")
        lines += [f"  {m:18s} " + ", ".join(f"{k} {v}" for k, v in settings.items())
                  for m, settings in self.baselines["training"].items() if settings]
        lines += [f"  {m:18s} left out: {why}" for m, why in self.left_out["training"].items()]
        lines.append("claims")
        lines += [f"  {k:30s} {f}" for k, f in self.findings().items()]
        return "\n".join(lines)

    def __repr__(self) -> str:
        name = self.data.get("label") or self.data.get("name") or self.data.get("video") or ""
        return f"<Evaluation {name} {self.frames} frames, {self.params['n_seeds']} seeds>".replace("  ", " ")

    __hash__ = None          # equal by content, which may change: not hashable

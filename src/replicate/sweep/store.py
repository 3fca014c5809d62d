"""The sweep's store: one folder per finished task, ``OUT/tasks/STAGE/KEY/``, and its readers.

A folder holds its task's result whole (built under a temporary name and renamed in,
:func:`replicate.outputs.output_folder`); no pickle: arrays in ``.npz``, the rest in JSON.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..archives import load_trajectory
from ..behaviour import BehaviourModel
from ..compare import Overlap
from ..evaluation import Fitted
from ..generators import BASELINES, MODELS, Fits
from ..outputs import MARKER

__all__ = ["folder", "done", "read_json", "overlaps_to_json", "load_track", "save_models", "load_baselines", "load_fit",
           "load_seed"]


def folder(root, stage: str, key: str) -> Path:
    """Where a task's result lives."""
    return Path(root) / "tasks" / stage / key


def done(root, stage: str, key: str) -> bool:
    """Whether the task's result is stored (its folder was renamed in whole)."""
    return (folder(root, stage, key) / MARKER).is_file()


def read_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def overlaps_to_json(scores: dict) -> dict:
    """``{side: {generator: {kind: Overlap}}}`` as JSON, with every pair's overlap."""
    return {side: {m: {k: {"mu": o.mu, "sigma": o.sigma, "per_pair": o.per_pair.tolist(), "pairs": o.pairs.tolist()}
                       for k, o in by_kind.items()} for m, by_kind in models.items()} for side, models in scores.items()}


def _overlaps_from_json(scores: dict) -> dict:
    return {side: {m: {k: Overlap.from_pairs(o["per_pair"], o["pairs"]) for k, o in by_kind.items()}
                   for m, by_kind in models.items()} for side, models in scores.items()}


def load_track(path: Path) -> dict:
    """A track task's result: ``{"Y", "reference", "fps"}``."""
    Y, fps = load_trajectory(path / "trajectories.npz")
    with np.load(path / "trajectories.npz", allow_pickle=False) as z:
        has_reference = "reference" in z.files
    reference = load_trajectory(path / "trajectories.npz", "reference")[0] if has_reference else None
    return {"Y": Y, "reference": reference, "fps": fps}


def save_models(path: Path, prefix: str, models: dict) -> None:
    """Each model as ``PREFIXNAME.npz``."""
    for name, model in models.items():
        model.save(path / f"{prefix}{name}")


def _load_baselines(path: Path, prefix: str, left_out: dict) -> Fits:
    return Fits({name: cls.load(path / f"{prefix}{name}.npz") for name, cls in BASELINES.items()
                 if (path / f"{prefix}{name}.npz").is_file()}, left_out)


def load_baselines(path: Path) -> tuple[Fits, Fits | None]:
    """A baselines task's result: the baselines fitted to the trajectory, and to its split's part (or None)."""
    meta = read_json(path / "baselines.json")
    left_out = meta["left_out"]
    return (_load_baselines(path, "", left_out["models"]),
            _load_baselines(path, "split-", left_out["split"]) if meta["split"] else None)


def load_fit(path: Path) -> Fitted:
    """A fit task's result: its own model of ours, beside the baselines task's models it read
    (``fit.json`` names that task; the baselines are stored there once for every setting)."""
    meta = read_json(path / "fit.json")
    models, split = load_baselines(path.parent.parent / "baselines" / meta["baselines"])

    def with_ours(prefix: str, baselines: Fits) -> Fits:
        return Fits({"ours": BehaviourModel.load(path / f"{prefix}ours.npz"), **baselines}, baselines.left_out)

    return Fitted(with_ours("", models), with_ours("split-", split) if meta["split"] else None,
                  meta["n_train"], meta["seconds"])


def load_seed(path: Path) -> dict:
    """A seed task's result: the record of :func:`replicate.evaluation.run_seed`."""
    record = read_json(path / "record.json")
    with np.load(path / "modes.npz", allow_pickle=False) as z:
        modes = {m: z[m] for m in MODELS if m in z.files}
    return {"seed": record["seed"], "scores": _overlaps_from_json(record["scores"]), "measures": record["measures"],
            "modes": modes, "drawn": np.asarray(record["drawn"], int), "seconds": record["seconds"]}

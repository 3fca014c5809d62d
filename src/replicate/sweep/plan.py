"""The sweep's task graph: every task of a sweep, keyed by a hash of its inputs."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..archives import load_trajectory, split_source
from ..errors import InputError
from ..hashing import file_digest, folder_digest, json_key, sources_digest
from ..sweepfile import AUTO, Sweep

__all__ = ["STAGES", "Task", "code_version", "plan", "label"]

#: The stages of the graph, in the order they run.
STAGES = ("track", "baselines", "fit", "seed", "setting")
#: The package, whose source makes up :func:`code_version`.
_PACKAGE = Path(__file__).resolve().parent.parent


def code_version() -> str:
    """The version of the code in every task key: ``VERSION+HASH``, the package version and the
    first 12 hex digits of :func:`~replicate.hashing.sources_digest` of the whole package. Any
    change to the package's source makes a new version: stored results of another version are
    not reused (conservative: a change to the command line's messages recomputes too)."""
    return f"{__version__}+{sources_digest(_PACKAGE)[:12]}"


@dataclass(frozen=True)
class Task:
    """One node of the graph.

    Attributes
    ----------
    stage : str
        One of :data:`STAGES`.
    key : str
        Its folder's name: a hash of its inputs.
    video, setting, seed
        Where in the sweep it belongs (``setting`` is the label of :func:`label`).
    track, baselines, fit : str or None
        The keys of the track, baselines and fit tasks it reads.
    seeds : tuple of str
        The keys of the seed tasks it reads (a setting task).
    """

    stage: str
    key: str
    video: str
    setting: str | None = None
    seed: int | None = None
    track: str | None = None
    baselines: str | None = None
    fit: str | None = None
    seeds: tuple = ()

    @property
    def deps(self) -> tuple:
        """``((stage, key), ...)``: the tasks it reads, in the order its function takes them."""
        named = tuple((stage, k) for stage, k in (("track", self.track), ("baselines", self.baselines),
                                                   ("fit", self.fit)) if k)
        return named + tuple(("seed", k) for k in self.seeds)


def label(setting: dict) -> str:
    """``"n_groups=4 junction=smooth"``: a setting's parameters, "auto" for those left to the data."""
    return " ".join(f"{k}={AUTO if v is None else v}" for k, v in setting.items())


def _trajectory_digest(spec: str | None) -> str | None:
    """The digest of a trajectory's content (``FILE`` or ``FILE:NAME``): its frames and frame
    rate, so that the same trajectory saved again keeps its key; the file's bytes where it does
    not load (its track task then reports why). None for None."""
    if spec is None:
        return None
    try:
        Y, fps = load_trajectory(*split_source(spec))
    except InputError:
        return file_digest(split_source(spec)[0])
    return hashlib.sha256(repr((Y.shape, fps)).encode() + np.ascontiguousarray(Y).tobytes()).hexdigest()


def _key(**parts) -> str:
    return json_key(**parts)[:24]


def plan(sweep: Sweep, code: str | None = None) -> dict:
    """Every task of a sweep, keyed by their inputs.

    Parameters
    ----------
    sweep : Sweep
    code : str, optional
        The code version in the keys (default :func:`code_version`).

    Returns
    -------
    dict
        ``{(stage, key): Task}`` in the order the stages run; tasks with the same key (settings
        sharing a fit) appear once.
    """
    code = code or code_version()
    tasks: dict = {}
    for v in sweep.videos:
        if v.trajectory:
            source = {"trajectory": _trajectory_digest(v.trajectory), "reference": _trajectory_digest(v.reference)}
        else:
            source = {"video": file_digest(v.video),
                      "annotations": None if v.annotations is None else folder_digest(v.annotations),
                      "auto_annotate": v.auto_annotate, "index_base": v.index_base,
                      "reference_video": None if v.reference_video is None else file_digest(v.reference_video),
                      "reference_annotations": None if v.reference_annotations is None
                      else folder_digest(v.reference_annotations)}
        tk = _key(stage="track", code=code, frames=v.frames, **source)
        tasks[("track", tk)] = Task("track", tk, v.name)
        # the baselines do not depend on the settings: every setting's fit reads the same
        bk = _key(stage="baselines", code=code, track=tk, train_share=sweep.train_share)
        tasks[("baselines", bk)] = Task("baselines", bk, v.name, track=tk)
        for setting in sweep.settings:
            params = {k: x for k, x in setting.items() if k != "junction"}
            name = label(setting)
            fk = _key(stage="fit", code=code, track=tk, params=params, train_share=sweep.train_share)
            tasks.setdefault(("fit", fk), Task("fit", fk, v.name, name, track=tk, baselines=bk))
            run = dict(code=code, fit=fk, pairs=sweep.pairs, junction=setting["junction"])
            seeds = []
            for s in range(sweep.seed, sweep.seed + sweep.n_seeds):
                sk = _key(stage="seed", seed=s, **run)
                tasks[("seed", sk)] = Task("seed", sk, v.name, name, s, track=tk, fit=fk)
                seeds.append(sk)
            stk = _key(stage="setting", seed=sweep.seed, n_seeds=sweep.n_seeds, **run)
            tasks[("setting", stk)] = Task("setting", stk, v.name, name, track=tk, fit=fk, seeds=tuple(seeds))
    return tasks

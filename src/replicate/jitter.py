"""Where a generated trajectory's high-frequency power comes from.

Our model's trajectory is the sum of three parts drawn from one seed
(:meth:`replicate.behaviour.BehaviourModel.sample_junctions`): the pieces as their groups draw
them, laid end to end; the junction corrections that join them; and the residual, each piece's
stretch of its group's misfits. :func:`jitter_sources` measures the acceleration power above 5 Hz of
each, against the training trajectory's (:func:`replicate.measures.acceleration_power`), so
that shaking the data do not have can be traced to its part.
"""

from __future__ import annotations

import numpy as np

from .behaviour import BehaviourModel
from .errors import InputError
from .measures import acceleration_power

__all__ = ["SOURCES", "jitter_sources"]

#: The parts measured, in the order they add up to the generated trajectory.
SOURCES = ("pieces", "junctions", "pieces + junctions", "residual", "generated")


def jitter_sources(model: BehaviourModel, Y: np.ndarray, fps: float, *, n_frames: int | None = None,
                   seeds=(0, 1, 2), junction: str | None = None, above: float = 5.0) -> dict:
    """Each part's high-frequency power against the training trajectory's, over seeds.

    Parameters
    ----------
    model : BehaviourModel
        Fitted to ``Y``.
    Y : (n_frames, d) ndarray
        The training trajectory.
    fps : float
    n_frames : int, optional
        Frames generated a seed (default ``len(Y)``).
    seeds : sequence of int
    junction : str, optional
        The junction measured (default the model's).
    above : float
        The frequency (Hz) above which power counts.

    Returns
    -------
    dict
        ``{source: (mean, standard error over seeds)}`` for every source of :data:`SOURCES`:
        ``"pieces"`` within pieces only (the accelerations across a junction left out),
        ``"junctions"`` the corrections alone, ``"pieces + junctions"`` the joined pieces,
        ``"residual"`` the residual alone, ``"generated"`` all three (the model's output).
        Ratios: 1 is the training's own power.
    """
    if not seeds:
        raise InputError("seeds=(): measure at least one seed")
    junction = junction or model.junction
    if junction == "none":
        raise InputError("junction='none' has no corrections to measure: give the junction to trace")
    n = len(Y) if n_frames is None else int(n_frames)
    ref = acceleration_power(Y, fps, above)
    ratios = {k: [] for k in SOURCES}
    for seed in seeds:
        off = model.sample_junctions(n, rng=seed, junctions=(junction, "none"), residual=False)
        on = model.sample_junctions(n, rng=seed, junctions=(junction,), residual=True)[junction][0]
        pieces, starts = off["none"][0], off["none"][2]
        joined = off[junction][0]
        parts = {"pieces": (pieces, starts), "junctions": (joined - pieces, None), "pieces + junctions": (joined, None),
                 "residual": (on - joined, None), "generated": (on, None)}
        for k, (X, st) in parts.items():
            ratios[k].append(acceleration_power(X, fps, above, st) / ref)
    return {k: (float(np.mean(v)), float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else 0.0)
            for k, v in ratios.items()}

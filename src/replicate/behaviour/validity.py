"""What a fitted behaviour model satisfies, stated once: checked before it is saved and after it
is loaded, so that a damaged archive is refused by name rather than generating nonsense.

Each failure raises :class:`~replicate.errors.InputError` naming the archive's field (``fps``,
``group3_b_var``, ``vlmm.n_labels``, ...) and what it must be.
"""

from __future__ import annotations

import numpy as np

from .._checks import FPS_RANGE
from ..errors import InputError

__all__ = ["check_model"]


def _need(ok, field: str, what: str) -> None:
    if not ok:
        raise InputError(f"{field} {what}")


def _array(x, field: str, shape: tuple, *, low: float | None = None, integer: bool = False) -> np.ndarray:
    """``x`` as an array of ``shape`` (None: any length) of finite reals, at least ``low``."""
    x = np.asarray(x)
    _need(x.dtype.kind in ("iu" if integer else "iuf"), field,
          f"must hold {'integers' if integer else 'real numbers'}, not {x.dtype}")
    _need(x.ndim == len(shape) and all(n is None or n == m for n, m in zip(shape, x.shape)), field,
          f"must have shape ({', '.join('n' if n is None else str(n) for n in shape)}), not {x.shape}")
    _need(np.isfinite(x).all(), field, "must be finite")
    _need(low is None or not x.size or x.min() >= low, field, f"must be at least {low}")
    return x


def _number(x, field: str, low: float, high: float = np.inf, *, below: bool = False) -> None:
    ok = isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) and np.isfinite(x)
    _need(ok and low <= x and (x < high if below else x <= high), field,
          f"is {x!r}: must be a number in [{low:g}, {high:g}{')' if below else ']'}")


def _whole(x, field: str, low: int) -> None:
    _need(isinstance(x, (int, np.integer)) and not isinstance(x, bool) and x >= low, field,
          f"is {x!r}: must be a whole number of at least {low}")


def _group(g, k: int, n_features: int) -> None:
    from .groups import DENSITIES

    p = f"group{k}_"
    _need(g.density in DENSITIES, p + "density", f"is {g.density!r}: must be one of {DENSITIES}")
    _whole(g.n_members_, p + "n_members", 1)
    # the PCA's own arrays are checked where every PCA is loaded (PCA.from_arrays)
    _need(len(g.pca_.mean_) == n_features, p + "pca_mean",
          f"must hold {n_features} values (the points and timings of a piece), not {len(g.pca_.mean_)}")
    m = len(g.pca_.components_)
    _array(g.b_mean_, p + "b_mean", (m,))
    _need(len(g.b_var_) == m or (len(g.b_var_) == 0 and g.n_members_ == 1), p + "b_var",
          f"must hold one variance per mode ({m})")
    _array(g.b_var_, p + "b_var", (len(g.b_var_),), low=0)
    _array(g.b_members_, p + "b_members", (None, len(g.b_var_)))
    _number(g.bandwidth_, p + "bandwidth", 0)
    durations = _array(g.durations_, p + "durations", (None,), low=0)
    _need(not len(durations) or (len(durations) == g.n_members_ and durations.min() > 0), p + "durations",
          f"must be none or the {g.n_members_} members' positive durations")
    q = len(g.frame_mean_)
    _need(q == (len(g.b_var_) if len(durations) else 0), p + "frame_mean",
          f"must hold one value per mode ({len(g.b_var_)}) where durations are drawn, and none elsewhere")
    _array(g.frame_mean_, p + "frame_mean", (q,))
    cov = _array(g.frame_cov_, p + "frame_cov", (q, q))
    _need(np.allclose(cov, cov.T), p + "frame_cov", "must be symmetric")
    w = np.linalg.eigvalsh(cov) if q else np.zeros(0)
    _need(w.min(initial=0) >= -1e-9 * np.abs(w).max(initial=0), p + "frame_cov", "must be positive semi-definite")
    _number(g.start_residual_var_, p + "start_residual_var", 0)
    _number(g.duration_residual_var_, p + "duration_residual_var", 0)


def _vlmm(v, K: int) -> None:
    _need(v.n_labels_ == K, "vlmm.n_labels", f"is {v.n_labels_!r}: the model has {K} groups")
    _whole(v.max_depth, "vlmm.max_depth", 0)
    _whole(v.keep_depth, "vlmm.keep_depth", 0)
    _number(v.p_min, "vlmm.p_min", 0, 1)
    _number(v.epsilon, "vlmm.epsilon", 0)
    _number(v.gamma_min, "vlmm.gamma_min", 0, 1 / K)
    _number(v.unseen, "vlmm.unseen", 0)
    _need(() in v.counts_, "vlmm.contexts", "must include the root, []")
    for c, counts in v.counts_.items():
        _need(len(c) <= v.max_depth and all(0 <= a < K for a in c), "vlmm.contexts",
              f"holds {list(c)}: a context is at most max_depth={v.max_depth} labels in [0, {K})")
        counts = _array(counts, "vlmm.contexts", (K,), low=0, integer=True)
        _need(counts.sum() > 0, "vlmm.contexts", f"{list(c)} has no counts")


def check_model(model) -> None:
    """Check that a fitted :class:`~replicate.behaviour.BehaviourModel` is one that fitting makes.

    Raises
    ------
    InputError
        Naming the first field that is not, and what it must be.
    """
    from .groups import DENSITIES
    from .model import JUNCTIONS

    params = model.get_params()
    _need(params["junction"] in JUNCTIONS, "params.junction", f"is {params['junction']!r}: must be one of {JUNCTIONS}")
    _need(params["group_density"] in DENSITIES, "params.group_density",
          f"is {params['group_density']!r}: must be one of {DENSITIES}")
    _whole(params["n_samples"], "params.n_samples", 2)
    _number(model.fps_, "fps", *FPS_RANGE)
    _whole(model.d_, "d", 1)
    _number(model.time_weight_, "time_weight", np.finfo(float).tiny)
    _number(model.timing_floor_, "timing_floor", 0, 1, below=True)
    _number(model.group_band_, "group_band", 0, model.fps_ / 2, below=True)
    K, d, n_samples = len(model.groups_), model.d_, params["n_samples"]
    _need(K >= 1 and model.n_groups_ == K, "groups", f"must be n_groups={model.n_groups_} of at least 1")
    pieces = _array(model.pieces_, "pieces", (None, 2), low=0, integer=True)
    _need((pieces[:, 1] > pieces[:, 0]).all(), "pieces", "must each end after they start")
    labels = _array(model.labels_, "labels", (len(pieces),), low=0, integer=True)
    _need(labels.max(initial=0) < K, "labels", f"must be group numbers below {K}")
    lengths = _array(model.label_lengths_, "label_lengths", (None,), low=1, integer=True)
    _need(lengths.sum() == len(labels), "label_lengths", f"must add up to the {len(labels)} labels")
    for k, g in enumerate(model.groups_):
        _group(g, k, n_samples * (d + 1))
    _vlmm(model.vlmm_, K)
    if model.residuals_ is not None:
        _need(len(model.residuals_) == K, "residual_lengths", f"must hold one length per group ({K})")
        for r in model.residuals_:
            _array(r, "residuals", (None, d))

"""Measures of generated behaviour beyond the overlaps: junctions, jitter, gestures, copying, spread.

Each takes plain ``(n_frames, d)`` trajectories. They back the book's "visual claims" and the
held-out evidence: whether generated pieces meet smoothly (:func:`junction_jumps`), shake
(:func:`high_frequency_ratio`), reproduce a gesture (:func:`swing_rate`), copy the training
recording (:func:`memorisation`), and spread as the data do (:func:`dispersion`).
"""

from __future__ import annotations

import numpy as np

#: The acceleration power above 5 Hz generated behaviour should have, against its data's
#: (:func:`high_frequency_ratio`): the jitter claim's bounds.
HIGH_FREQUENCY_BOUNDS = (0.7, 1.3)
#: A margin within this many standard errors of zero is inconclusive (a two-sided 5% level).
Z_VERDICT = 2.0

__all__ = ["HIGH_FREQUENCY_BOUNDS", "Z_VERDICT", "verdict", "junction_jumps", "high_frequency_ratio", "acceleration_power", "swing_rate", "memorisation", "dispersion",
           "piece_weighted_spread", "group_spread_shares", "spread", "dispersion_se"]


def spread(Y: np.ndarray) -> float:
    """RMS distance of the frames of ``Y`` to their mean: the trajectory's scale, in its units."""
    Y = np.asarray(Y, float)
    return float(np.sqrt(((Y - Y.mean(axis=0)) ** 2).sum(axis=1).mean()))


def verdict(margin: float, se: float, z: float = Z_VERDICT, strict: bool = True) -> str:
    """``"holds"`` where ``margin > z·se``, ``"fails"`` where ``margin < -z·se``, else ``"inconclusive"``.

    A margin of exactly zero without error is inconclusive for a ``strict`` claim (one value
    ahead of another) and holds for one that admits equality (within a bound, at most).
    """
    if margin > z * se or (not strict and margin == 0 and se == 0):
        return "holds"
    if margin < -z * se:
        return "fails"
    return "inconclusive"


def junction_jumps(Y: np.ndarray, starts: np.ndarray) -> dict:
    """Steps at the junctions between generated pieces against the steps inside them.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
        A generated trajectory.
    starts : (n_pieces,) int ndarray
        The first frame of each piece (``BehaviourModel.sample_pieces``); the step into frame
        ``starts[i] > 0`` crosses a junction.

    Returns
    -------
    dict
        ``junction`` and ``within``: median step norms; ``ratio``: their quotient (about 1 for
        smooth junctions; NaN without a junction).
    """
    Y = np.asarray(Y, float)
    steps = np.linalg.norm(np.diff(Y, axis=0), axis=1)
    at = np.zeros(len(steps), bool)
    starts = np.asarray(starts, int)
    at[starts[(starts > 0) & (starts < len(Y))] - 1] = True
    if not at.any() or at.all():
        return {"junction": float("nan"), "within": float("nan"), "ratio": float("nan")}
    junction, within = float(np.median(steps[at])), float(np.median(steps[~at]))
    return {"junction": junction, "within": within, "ratio": junction / within}


def high_frequency_ratio(Y: np.ndarray, reference: np.ndarray, fps: float, above: float = 5.0) -> float:
    """Power of the acceleration above ``above`` Hz, relative to the reference's (all modes).

    Values well above 1 mean jitter: frame-to-frame shaking that the original does not have.
    """
    return acceleration_power(Y, fps, above) / acceleration_power(reference, fps, above)


def acceleration_power(Y: np.ndarray, fps: float, above: float = 5.0, starts: np.ndarray | None = None) -> float:
    """Welch power of the acceleration (second difference) above ``above`` Hz, summed over modes.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
    fps : float
    above : float
    starts : (n_pieces,) int ndarray, optional
        Where pieces start: the accelerations whose three frames straddle a start are left
        out (set to 0 and the power rescaled by the share kept), to measure within pieces only.

    Returns
    -------
    float
    """
    from scipy.signal import welch

    acc = np.diff(np.asarray(Y, float), n=2, axis=0)
    keep = np.ones(len(acc), bool)
    if starts is not None:
        s = np.asarray(starts, int)
        s = s[s > 0]
        # acc[t] uses frames t, t+1, t+2: it straddles start s for t = s - 2 and t = s - 1
        for shift in (2, 1):
            keep[np.clip(s - shift, 0, len(acc) - 1)] = False
        acc = np.where(keep[:, None], acc, 0.0)
    f, p = welch(acc, fs=fps, nperseg=min(256, len(acc)), axis=0)
    return float(p[f >= above].sum() / max(keep.mean(), 1e-12))


def swing_rate(Y: np.ndarray, fps: float, mode: int = 0, reference: np.ndarray | None = None,
               amplitude: float = 0.5) -> float:
    """Completed swings (half cycles) per second in one mode: alternating extremes at least ``amplitude``
    standard deviations (of ``reference``, default ``Y``) apart.

    A head shake ("no") is a run of such swings in the mode that carries yaw; counting them
    tells whether a generated video reproduces the gesture, not only its distribution.
    """
    x = np.asarray(Y, float)[:, mode]
    ref = x if reference is None else np.asarray(reference, float)[:, mode]
    step = amplitude * ref.std()
    swings, state, extreme = 0, 0, x[0]          # state: +1 rising, -1 falling, 0 not yet moved
    for v in x[1:]:                               # hysteresis: a turn counts once it exceeds `step`
        if state >= 0 and v <= extreme - step:
            swings += state == 1
            state, extreme = -1, v
        elif state <= 0 and v >= extreme + step:
            swings += state == -1
            state, extreme = 1, v
        elif state == 1:
            extreme = max(extreme, v)
        elif state == -1:
            extreme = min(extreme, v)
    return swings / (len(x) / fps)


def memorisation(Y: np.ndarray, training: np.ndarray, radius: float = 0.05) -> float:
    """Share of the frames of ``Y`` lying within ``radius`` times the training spread of some
    training frame.

    A generator that replays its recording scores near 1; an independent sample of the same
    behaviour scores what chance gives at that radius (its value is the reference).

    Parameters
    ----------
    Y : (n_frames, d) ndarray
    training : (n_training, d) ndarray
    radius : float
        Relative to :func:`spread` of ``training`` (0.05: a twentieth of the data's RMS spread).

    Returns
    -------
    float in [0, 1]
    """
    from scipy.spatial import cKDTree

    training = np.asarray(training, float)
    r = radius * spread(training)
    # only whether a neighbour lies within r matters: bounding the search there lets the tree
    # prune (in 30 dimensions an unbounded search visits nearly every training frame, so its
    # cost grew with the product of the lengths); frames without one get an infinite distance
    dist, _ = cKDTree(training).query(np.asarray(Y, float), k=1, distance_upper_bound=r * (1 + 1e-9))
    return float(np.mean(dist <= r))


def dispersion(Y: np.ndarray, training: np.ndarray, modes: int = 6) -> np.ndarray:
    """Per-mode ratio of the standard deviation of ``Y`` to that of ``training``.

    Returns
    -------
    (min(modes, d),) ndarray
        1 where the generated behaviour spreads as the data do; under 1, it is too tame.
    """
    Y, training = np.asarray(Y, float), np.asarray(training, float)
    k = min(modes, Y.shape[1])
    return Y[:, :k].std(axis=0) / training[:, :k].std(axis=0)


def dispersion_se(parts: list[np.ndarray], training: np.ndarray, modes: int = 6) -> np.ndarray:
    """Jackknife standard error, over ``parts``, of :func:`dispersion` of the parts pooled.

    Each part (a seed's generated trajectory) is left out in turn; the spread of the others pooled
    varies as much as the pooled estimate does from one draw of parts to another.

    Parameters
    ----------
    parts : list of (n_frames_k, d) ndarray
    training : (n_frames, d) ndarray
    modes : int

    Returns
    -------
    (min(modes, d),) ndarray
        0 for a single part.
    """
    k = min(modes, np.asarray(parts[0]).shape[1])
    n = len(parts)
    if n < 2:
        return np.zeros(k)
    parts = [np.asarray(p, float)[:, :k] for p in parts]
    scale = np.asarray(training, float)[:, :k].std(axis=0)
    center = np.concatenate(parts).mean(axis=0)          # sums about a common centre keep precision
    s1 = np.array([(p - center).sum(axis=0) for p in parts])
    s2 = np.array([((p - center) ** 2).sum(axis=0) for p in parts])
    counts = np.array([len(p) for p in parts], float)[:, None]
    rest = lambda a: a.sum(axis=0) - a                    # every part's leave-one-out total
    n_rest = rest(counts)
    loo = np.sqrt(np.maximum(rest(s2) / n_rest - (rest(s1) / n_rest) ** 2, 0)) / scale
    return np.sqrt((n - 1) / n * ((loo - loo.mean(axis=0)) ** 2).sum(axis=0))


def piece_weighted_spread(Y: np.ndarray, pieces: np.ndarray, modes: int = 6) -> np.ndarray:
    """Per mode, the spread of ``Y`` with every piece weighted equally, against its frames' spread.

    A generator that draws pieces as a group model weighs its members (each once, whatever its
    length) reproduces about the first; the data have the second. Where long pieces carry the
    large excursions (a long look-away), the ratio is well under 1, and so is the generator's
    :func:`dispersion`.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
    pieces : (n_pieces, 2) int ndarray
        Inclusive (start, end) frames; a piece's frames are ``start .. end - 1`` (its end is the
        next piece's start).
    modes : int

    Returns
    -------
    (min(modes, d),) ndarray
        ``sqrt(piece-weighted / frame-weighted)`` mean squared deviation from the mean of ``Y``.
    """
    Y = np.asarray(Y, float)
    pieces = np.asarray(pieces, int)
    k = min(modes, Y.shape[1])
    dev2 = (Y[:, :k] - Y[:, :k].mean(axis=0)) ** 2
    cum = np.vstack([np.zeros(k), np.cumsum(dev2, axis=0)])
    sums, frames = cum[pieces[:, 1]] - cum[pieces[:, 0]], pieces[:, 1] - pieces[:, 0]
    return np.sqrt((sums / frames[:, None]).mean(axis=0) / (sums.sum(axis=0) / frames.sum()))


def group_spread_shares(Y: np.ndarray, pieces: np.ndarray, labels: np.ndarray, generated: np.ndarray,
                        generated_labels: np.ndarray, mode: int = 0) -> dict:
    """Which groups carry a mode's spread, in the training trajectory and in generated ones.

    A generated spread falls short where the groups that carry the large excursions get fewer
    of the generated frames than of the data's, or move less within them. Each group's share of
    the frames and its part of the mode's mean squared deviation from the training mean tell
    which: the parts add up to the squared spread ratio (1 for the data's frames in pieces).

    Parameters
    ----------
    Y : (n_frames, d) ndarray
        The training trajectory.
    pieces : (n_pieces, 2) int ndarray
        Its pieces, inclusive (start, end) frames; a piece's frames are ``start .. end - 1``.
    labels : (n_pieces,) int ndarray
        The group of each piece.
    generated : (n_generated, d) ndarray
        Generated frames (several seeds concatenated, if wanted).
    generated_labels : (n_generated,) int ndarray
        The group of each generated frame (:meth:`BehaviourModel.sample`'s states).
    mode : int
        The column of ``Y`` measured.

    Returns
    -------
    dict
        ``frames`` and ``moment``: ``{"data": (n_groups,), "generated": (n_groups,)}`` ndarrays,
        each group's share of the frames and its part of the mean squared deviation of column
        ``mode`` from the training mean, over the training's mean squared deviation in its
        pieces' frames.
    """
    Y, generated = np.asarray(Y, float), np.asarray(generated, float)
    pieces, labels, generated_labels = (np.asarray(a, int) for a in (pieces, labels, generated_labels))
    n_groups = int(max(labels.max(), generated_labels.max())) + 1
    frame_labels = np.full(len(Y), -1)
    for (a, b), g in zip(pieces, labels):
        frame_labels[a:b] = g
    inside = frame_labels >= 0
    centre = Y[:, mode].mean()
    dev2, gen2 = (Y[inside, mode] - centre) ** 2, (generated[:, mode] - centre) ** 2
    scale = dev2.mean()
    return {"frames": {"data": np.bincount(frame_labels[inside], minlength=n_groups) / inside.sum(),
                       "generated": np.bincount(generated_labels, minlength=n_groups) / len(generated)},
            "moment": {"data": np.bincount(frame_labels[inside], dev2, n_groups) / inside.sum() / scale,
                       "generated": np.bincount(generated_labels, gen2, n_groups) / len(generated) / scale}}

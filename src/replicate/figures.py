"""Figures: frame strips, landmark overlays, the appearance model's and the trajectories' plots.

Frames are ``(height, width, 3)`` uint8 arrays in BGR order, as in OpenCV; they are converted to RGB
only when drawn with matplotlib. Points are ``(n_points, 2)`` arrays in (x, y) pixel order.

References
----------
.. [1] F. Bettinger and T. F. Cootes, "A model of facial behaviour", FG 2004, Figure 2 (frames of
   the training video "taken every 4 seconds").
"""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from .errors import InputError

__all__ = ["frame_strip", "draw_landmarks", "mode_gallery", "fit_before_after", "errors_over_time", "trajectory_3d", "training_against_heldout",
           "basin_plot", "capacity_curves", "acceleration_spectrum", "overlap_scores"]


def frame_strip(frames, times: Sequence[float] | None = None, ncols: int | None = None,
                title: str | None = None, width: float = 2.0):
    """Lay frames out in a grid, each labelled with its time, as in the paper's Figure 2.

    Parameters
    ----------
    frames : (n, height, width, 3) uint8 ndarray or sequence of such frames
        BGR frames.
    times : (n,) array_like of float, optional
        The time of each frame in seconds, written under it as ``"12 s"``. ``None`` writes no
        labels.
    ncols : int, optional
        Frames per row; by default all frames in one row, at most 6.
    title : str, optional
        Figure title.
    width : float
        Width of one frame in inches.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per frame (unused grid cells are removed), without ticks.

    Raises
    ------
    ValueError
        If there are no frames, or ``times`` has a different length.

    References
    ----------
    Bettinger & Cootes (2004), Figure 2.
    """
    import matplotlib.pyplot as plt

    frames = [np.asarray(f) for f in frames]
    n = len(frames)
    if n == 0:
        raise InputError("frame_strip: no frames to show")
    if times is not None and len(times) != n:
        raise InputError(f"frame_strip: {len(times)} times for {n} frames")
    ncols = min(n, 6) if ncols is None else max(1, min(int(ncols), n))
    nrows = -(-n // ncols)
    h, w = frames[0].shape[:2]
    label_h = 0.25 if times is not None else 0.05
    fig, axes = plt.subplots(nrows, ncols, squeeze=False,
                             figsize=(ncols * width, nrows * (width * h / w + label_h) + (0.4 if title else 0)))
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.remove()
            continue
        ax.imshow(cv2.cvtColor(frames[k], cv2.COLOR_BGR2RGB))
        ax.set_xticks([])
        ax.set_yticks([])
        if times is not None:
            ax.set_xlabel(_format_seconds(times[k]), fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def _format_seconds(t: float) -> str:
    """``4.0 -> '4 s'``, ``4.5 -> '4.5 s'``, ``4.333 -> '4.33 s'``."""
    return f"{float(t):.2f}".rstrip("0").rstrip(".") + " s"


def draw_landmarks(frame: np.ndarray, points: np.ndarray, color=(0, 255, 0), radius: int = 1) -> np.ndarray:
    """Draw points on a copy of a frame.

    Parameters
    ----------
    frame : (height, width, 3) uint8 ndarray
        BGR image; it is not modified.
    points : (n_points, 2) ndarray
        (x, y) pixel coordinates; sub-pixel positions are drawn with 4 bits of sub-pixel
        precision. Non-finite points are skipped.
    color : (int, int, int)
        BGR colour.
    radius : int
        Circle radius in pixels (filled, anti-aliased).

    Returns
    -------
    (height, width, 3) uint8 ndarray
        A new image with the points drawn.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise InputError(f"draw_landmarks: points of shape {points.shape}, expected (n_points, 2) in (x, y)")
    out = np.ascontiguousarray(frame, dtype=np.uint8).copy()
    shift = 4
    for x, y in points[np.isfinite(points).all(axis=1)]:
        centre = (int(round(x * (1 << shift))), int(round(y * (1 << shift))))
        cv2.circle(out, centre, int(radius) << shift, tuple(int(c) for c in color), -1,
                   lineType=cv2.LINE_AA, shift=shift)
    return out


# --- the appearance model ---------------------------------------------------------------------------

def mode_gallery(model, n_modes: int = 3, k: float = 2.0, scale: float = 2.0):
    """The mean face and the faces at ``±k`` standard deviations along the first modes.

    Parameters
    ----------
    model : replicate.aam.AAM
    n_modes : int
        Rows: one per appearance mode.
    k : float
        Multiples of each mode's standard deviation.
    scale : float
        Size of the faces relative to the model's reference frame.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    n_modes = min(n_modes, model.n_params)
    w, h = (np.array(model.frame_.size) * scale * 1.15).astype(int) // 2 * 2
    T = np.array([[scale, 0, w / 2], [0, scale, h / 2]])
    fig, axes = plt.subplots(n_modes, 3, figsize=(6, 2.2 * n_modes), squeeze=False)
    for i in range(n_modes):
        for j, mult in enumerate((-k, 0.0, k)):
            c = np.zeros(model.n_params)
            c[i] = mult * model.param_std_[i]
            axes[i, j].imshow(model.synthesise(c, T, (w, h), background=255.0), cmap="gray", vmin=0, vmax=255)
            axes[i, j].set_axis_off()
            axes[i, j].set_title(f"mode {i + 1}: {mult:+g}σ" if mult else "mean", fontsize=9)
    fig.tight_layout()
    return fig


def fit_before_after(frame: np.ndarray, start: np.ndarray, result, title: str | None = None):
    """A frame with the search's starting shape (red) and its result (green), and the error per iteration.

    Parameters
    ----------
    frame : (height, width, 3) uint8 ndarray
        BGR frame.
    start : (n_points, 2) ndarray
        The starting landmarks.
    result : replicate.aam.FitResult
        The search's outcome (its ``shape`` and ``history_error``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(10, 3.2), width_ratios=[1, 1, 0.9])
    for a, pts, colour, label in ((ax[0], start, (0, 0, 255), "start"), (ax[1], result.shape, (0, 200, 0), "result")):
        a.imshow(cv2.cvtColor(draw_landmarks(frame, pts, color=colour, radius=1), cv2.COLOR_BGR2RGB))
        a.set_axis_off()
        a.set_title(label, fontsize=9)
    ax[2].semilogy(result.history_error, "o-")
    ax[2].set_xlabel("iteration")
    ax[2].set_ylabel("grey-level error")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def errors_over_time(errors: dict, fps: float, bounds=(0.02, 0.05)):
    """Landmark error (fraction of the inter-ocular distance) against time, one panel per video.

    Parameters
    ----------
    errors : dict of str to (n_frames,) ndarray
    fps : float
    bounds : sequence of float
        Levels drawn as dashed lines.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(errors), 1, figsize=(10, 1.9 * len(errors)), squeeze=False)
    for a, (name, e) in zip(axes[:, 0], errors.items()):
        a.plot(np.arange(len(e)) / fps, 100 * np.asarray(e), lw=0.7)
        for b in bounds:
            a.axhline(100 * b, ls="--", lw=0.8, color="grey")
        a.set_ylabel("error (% IOD)")
        a.set_title(name, fontsize=9, loc="left")
        a.set_ylim(0, max(100 * max(bounds) * 1.2, 100 * float(np.max(e)) * 1.05))
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def trajectory_3d(trajectories: dict, modes=(0, 1, 2), title: str | None = None, ncols: int = 2):
    """Trajectories in three appearance modes, in 3-D (the panels of the paper's Figure 4).

    Parameters
    ----------
    trajectories : dict of str to (n_frames, n_params) ndarray
        One panel each, ``ncols`` to a row (four panels: two by two, each large enough to read
        at the book's width).
    modes : (int, int, int)
        The modes on the axes (0-based).
    title : str, optional
    ncols : int
        Panels per row.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    ncols = max(1, min(ncols, len(trajectories)))
    nrows = -(-len(trajectories) // ncols)
    fig = plt.figure(figsize=(5.5 * ncols, 5 * nrows))
    for k, (name, Y) in enumerate(trajectories.items()):
        ax = fig.add_subplot(nrows, ncols, k + 1, projection="3d")
        Y = np.asarray(Y)
        ax.plot(*(Y[:, m] for m in modes), lw=0.6)
        ax.set_xlabel(f"c{modes[0] + 1}")
        ax.set_ylabel(f"c{modes[1] + 1}")
        ax.set_zlabel(f"c{modes[2] + 1}")
        ax.set_title(name, fontsize=11)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def basin_plot(basin: dict):
    """Success rate against initial displacement, one panel per kind of displacement (shift,
    rotation, scale), as :func:`~replicate.aam.diagnostics.convergence_basin` measures it.

    Parameters
    ----------
    basin : dict
        From :func:`replicate.aam.diagnostics.convergence_basin`.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per kind of displacement, the success rate in percent.
    """
    import matplotlib.pyplot as plt

    units = {"translation": "fraction of face width", "rotation": "degrees", "scale": "relative scale"}
    fig, axes = plt.subplots(1, len(basin), figsize=(3.4 * len(basin), 2.8), squeeze=False)
    for a, (axis, (values, rates)) in zip(axes[0], basin.items()):
        order = np.argsort(values)
        a.plot(values[order], 100 * rates[order], "o-")
        a.set_xlabel(f"{axis} ({units.get(axis, '')})")
        a.set_ylim(-5, 105)
    axes[0, 0].set_ylabel("success (%)")
    fig.tight_layout()
    return fig


def capacity_curves(capacities: dict):
    """The capacity validation of each model: held-out point error against parameters.

    Parameters
    ----------
    capacities : dict
        Name to a model's ``capacity_`` (:func:`replicate.aam.build_from_annotations`); models
        whose capacity was not validated are left out.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per model: every setting fitted (those beyond the speed budget are not), the
        shape model's own floor for every setting tried (grey), the defaults ringed, the choice
        starred.
    """
    import matplotlib.pyplot as plt

    from .aam.capacity import DEFAULTS, curve_row

    shown = {k: c for k, c in capacities.items() if c.get("how") == "validated"}
    fig, axes = plt.subplots(1, max(1, len(shown)), figsize=(3.6 * max(1, len(shown)), 3.0), squeeze=False)
    for a, (name, cap) in zip(axes[0], shown.items()):
        rows = cap["curve"]
        x = np.array([r["n_params"] for r in rows])
        err = 100 * np.array([np.nan if r["error_mean"] is None else r["error_mean"] for r in rows])
        ok = ~np.isnan(err)
        a.scatter(x[ok], err[ok], color="C0", label="within budget")
        a.scatter(x, 100 * np.array([r["floor_mean"] for r in rows]), color="0.6", marker="_", s=80,
                  label="shape model's floor")
        d, c = curve_row(rows, DEFAULTS), curve_row(rows, cap["settings"])
        a.scatter([x[d]], [err[d]], s=160, facecolors="none", edgecolors="C1", label="defaults")
        a.scatter([x[c]], [err[c]], s=120, marker="*", color="C3", label="chosen")
        a.set_title(name)
        a.set_xlabel("appearance parameters")
    axes[0, 0].set_ylabel("held-out point error (% IOD)")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


# --- behaviour -------------------------------------------------------------------------------------

def acceleration_spectrum(trajectories: dict, fps: float, mode: int = 0, ax=None):
    """Power spectrum of the acceleration (second difference) of one mode, per trajectory.

    Jitter, the AR process's visual flaw in the paper, shows as excess power at high
    frequencies.

    Parameters
    ----------
    trajectories : dict of str to (n_frames, d) ndarray
    fps : float
    mode : int
        The appearance mode (0-based).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt
    from scipy.signal import welch

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.2))
    for name, Y in trajectories.items():
        acc = np.diff(np.asarray(Y)[:, mode], n=2)
        f, p = welch(acc, fs=fps, nperseg=min(256, len(acc)))
        ax.semilogy(f, p, label=name, lw=1)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"power of the acceleration of c{mode + 1}")
    ax.legend(fontsize=8)
    ax.figure.tight_layout()
    return ax.figure


def overlap_scores(evaluations: dict, generators: dict | None = None):
    """Table 1 as bars: each generator's mean overlap per video, with ±2 standard errors over the seeds.

    Parameters
    ----------
    evaluations : dict of str to replicate.results.Evaluation
        One per video, keyed by its title on the x axis.
    generators : dict of str to str, optional
        The generators to draw and their legend titles (default: every generator of
        :data:`replicate.generators.MODELS`, titled by :data:`~replicate.generators.TITLES`).

    Returns
    -------
    matplotlib.figure.Figure
        Rows: against the training video, held out; columns: position, speed. A generator a
        video did not score (held out on too short a split) leaves its bar out.
    """
    import matplotlib.pyplot as plt

    from .generators import MODELS, TITLES

    generators = generators or {m: TITLES[m] for m in MODELS}
    titles = list(evaluations)
    fig, axes = plt.subplots(2, 2, figsize=(9, 5.6), sharey=True)
    width = 0.8 / len(generators)
    x = np.arange(len(titles))
    for row, (side, side_title) in enumerate((("training", "against the training video"), ("heldout", "held out"))):
        for col, kind in enumerate(("position", "speed")):
            ax = axes[row, col]
            for k, (m, label) in enumerate(generators.items()):
                scores = [evaluations[t].score(side, m, kind) for t in titles]
                mean = np.array([np.nan if s is None else s.mean for s in scores])
                se = np.array([np.nan if s is None else s.se for s in scores])
                ax.bar(x + (k - (len(generators) - 1) / 2) * width, mean, width, yerr=2 * se, capsize=2,
                       label=label if row == col == 0 else None)
            ax.set_xticks(x, titles, fontsize=8)
            ax.set_ylim(0, 1)
            ax.set_title(f"{kind}, {side_title}", fontsize=10)
            ax.grid(axis="y", alpha=0.3)
        axes[row, 0].set_ylabel("Bhattacharyya overlap")
    fig.legend(loc="lower center", ncol=len(generators), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig


def training_against_heldout(evaluations: dict, generators: dict | None = None):
    """Each generator's overlap against its training video (x) and held out (y), per video.

    A generator that learned the behaviour lies near the diagonal; one that copies its recording
    lies far right of it: excellent against what it copied, no better than the others on data
    it never saw.

    Parameters
    ----------
    evaluations : dict of str to replicate.results.Evaluation
        One per video, keyed by its label (written beside its points).
    generators : dict of str to str, optional
        The generators to draw and their legend titles (default: every generator of
        :data:`replicate.generators.MODELS` but ours without residuals).

    Returns
    -------
    matplotlib.figure.Figure
        Columns: position, speed; ±2 standard errors over the seeds on both axes.
    """
    import matplotlib.pyplot as plt

    from .generators import MODELS, TITLES

    generators = generators or {m: TITLES[m] for m in MODELS if m != "ours_no_residuals"}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.8))
    markers = "osD^vP*X"
    for ax, kind in zip(axes, ("position", "speed")):
        for k, (m, label) in enumerate(generators.items()):
            points = [(title, ev.score("training", m, kind), ev.score("heldout", m, kind))
                      for title, ev in evaluations.items()]
            points = [(t, a, b) for t, a, b in points if a is not None and b is not None]
            if not points:
                continue
            x, y = np.array([a.mean for _, a, _ in points]), np.array([b.mean for _, _, b in points])
            ax.errorbar(x, y, xerr=[2 * a.se for _, a, _ in points], yerr=[2 * b.se for _, _, b in points],
                        fmt=markers[k % len(markers)], color=f"C{k}", label=label, capsize=2, ms=5)
            for (t, _, _), xi, yi in zip(points, x, y):
                ax.annotate(t, (xi, yi), textcoords="offset points", xytext=(3, 3), fontsize=6, color=f"C{k}")
        lo = min(ax.get_xlim()[0], ax.get_ylim()[0])
        ax.plot([lo, 1], [lo, 1], color="0.6", lw=0.8, ls="--")
        ax.set_xlabel(f"{kind} overlap, against the training video")
        ax.set_ylabel(f"{kind} overlap, held out")
        ax.set_title(kind, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig

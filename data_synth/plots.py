"""Plots of a rendered sequence's ground truth: its action timeline against the motion it drives."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["plot_timeline"]


def plot_timeline(folder, start: int = 0, stop: int | None = None, ax=None):
    """Draw the actions of a sequence as bars above its head yaw, pitch and mouth opening.

    Parameters
    ----------
    folder : str or Path
        A folder written by :func:`data_synth.generate.render_sequence`.
    start, stop : int
        Frame range to show (default: all).
    ax : (2,) sequence of matplotlib Axes, optional
        Where to draw (actions, signals); a new figure if omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    folder = Path(folder)
    meta = json.loads((folder / "meta.json").read_text())
    actions = json.loads((folder / "actions.json").read_text())
    pose = np.load(folder / "pose.npy")
    lm = np.load(folder / "landmarks.npy")
    stop = len(pose) if stop is None else min(stop, len(pose))
    fps = meta["fps"]
    if ax is None:
        fig, ax = plt.subplots(2, 1, figsize=(10, 4), sharex=True, height_ratios=[1, 1.6])
    fig = ax[0].figure
    kinds = sorted({a["action"] for a in actions})
    colours = plt.get_cmap("tab10")
    for a in actions:
        if a["end"] <= start or a["start"] >= stop:
            continue
        row = kinds.index(a["action"])
        ax[0].barh(row, (a["end"] - a["start"]) / fps, left=a["start"] / fps, height=0.7,
                   color=colours(row % 10))
    ax[0].set_yticks(range(len(kinds)), kinds, fontsize=8)
    ax[0].invert_yaxis()
    t = np.arange(start, stop) / fps
    cols = meta["pose_columns"]
    iod = np.linalg.norm(lm[start:stop, 36] - lm[start:stop, 45], axis=1)
    gap = (lm[start:stop, 66, 1] - lm[start:stop, 62, 1]) / iod
    ax[1].plot(t, pose[start:stop, cols.index("yaw_deg")], lw=1, label="yaw (deg)")
    ax[1].plot(t, pose[start:stop, cols.index("pitch_deg")], lw=1, label="pitch (deg)")
    ax[1].plot(t, 100 * gap, lw=1, label="lip gap (% inter-ocular)")
    ax[1].set_xlabel("time (s)")
    ax[1].legend(fontsize=8, ncols=3, loc="upper right")
    ax[1].set_xlim(start / fps, stop / fps)
    fig.suptitle(f"{meta['scenario']}: actions and the motion they drive")
    fig.tight_layout()
    return fig

"""Benchmark: how the behaviour model's stages scale with the trajectory length.

Times segmentation, sub-trajectory extraction, grouping, the group models, the VLMM, the whole
``BehaviourModel.fit`` and sampling 20000 frames, for N = 2500 ... 20000 frames of a
14-parameter trajectory, with the model's default settings; then grouping 2000 sub-trajectories
alone. Prints a table, the growth exponents (log-log slopes) and the targets: fit of 20000 x 14
within 30 s, grouping 2000 sub-trajectories within 10 s, sampling 20000 frames within 5 s.

    python bench/behaviour_scaling.py [--sizes 2500 5000 10000 20000]
"""

import argparse
import time

import numpy as np

from replicate.behaviour import (VLMM, BehaviourModel, GroupModel, extract_subtrajectories,
                                 group_subtrajectories, segment)
from replicate.behaviour.model import default_n_groups, default_p_min

FPS = 25.0
D = 14
ACTIONS = [(0, 1), (1, 0), (1, 0), (0, 2), (2, 0)]     # (start node, end node)


def next_action(history, rng):
    """At node 1: action 1 after ``4 0``, else 2; at node 0: 0 or 3; at node 2: 4."""
    end = ACTIONS[history[-1]][1]
    if end == 1:
        return 1 if len(history) > 1 and history[-2] == 4 else 2
    return (0 if rng.random() < 0.5 else 3) if end == 0 else 4


def source(n_frames, seed=0):
    """A 14-D behaviour like the tests': five eased, bumped moves between three nodes, each
    followed by a hold, ordered by a second-order grammar (``4 0`` -> 1, other ``x 0`` -> 2)."""
    geo = np.random.default_rng(2004)                  # the same geometry for every length
    nodes = geo.normal(0.0, 3.0, (3, D))
    bumps = geo.normal(0.0, 1.0, (5, D))
    rng = np.random.default_rng(seed)
    frames, history, total = [], [0], 0
    pos = nodes[0]
    while total < n_frames:
        a = history[-1]
        end = nodes[ACTIONS[a][1]] + 0.02 * rng.standard_normal(D)
        n = int(rng.integers(8, 13))
        u = np.arange(1, n + 1) / n
        frames += [pos + np.outer((1 - np.cos(np.pi * u)) / 2, end - pos)
                   + np.outer(np.sin(np.pi * u), rng.uniform(0.8, 1.2) * bumps[a]),
                   np.repeat(end[None], 8, axis=0)]
        total, pos = total + n + 8, end
        history.append(next_action(history, rng))
    Y = np.concatenate(frames)[:n_frames]
    return Y + 0.03 * rng.standard_normal(Y.shape)


def timed(f, *args, **kwargs):
    t = time.perf_counter()
    out = f(*args, **kwargs)
    return out, time.perf_counter() - t


def stages(Y, settings: BehaviourModel) -> tuple[dict, int]:
    """Seconds per stage, run as ``BehaviourModel.fit`` runs them, and the number of pieces."""
    t = {}
    seg, t["segment"] = timed(segment, Y, settings.n_neighbours, settings.every)
    pieces = seg.pieces()
    K, p_min = default_n_groups(len(pieces)), default_p_min(len(pieces))
    sub, t["sub-trajectories"] = timed(extract_subtrajectories, Y, pieces, FPS, settings.n_samples)
    grouping, t["grouping"] = timed(group_subtrajectories, sub.s.reshape(len(pieces), -1), K)
    vectors = sub.vectors(settings._time_weight(Y, sub.delta))
    _, t["group models"] = timed(lambda: [GroupModel(settings.group_components).fit(vectors[grouping.labels == k], Y.shape[1])
                                          for k in range(K)])
    _, t["VLMM"] = timed(VLMM(settings.max_depth, p_min, p_min, settings.divergence).fit,
                         grouping.labels, n_labels=K)
    return t, len(pieces)


def slope(x, y) -> float:
    return float(np.polyfit(np.log(x), np.log(np.maximum(y, 1e-6)), 1)[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[2500, 5000, 10000, 20000])
    args = ap.parse_args()
    settings = BehaviourModel()
    rows, counts = [], []
    for n in args.sizes:
        Y = source(n)
        t, n_pieces = stages(Y, settings)
        model, t["total fit"] = timed(BehaviourModel(**settings.get_params()).fit, Y, FPS)
        _, t["sample 20000"] = timed(model.sample, 20000, rng=0)
        rows.append(t)
        counts.append(n_pieces)
    names = list(rows[0])
    print(f"BehaviourModel defaults: n_groups from the data (12 from 60 pieces), n_samples={settings.n_samples}, "
          f"max_depth={settings.max_depth}; {D}-D trajectory at {FPS:g} fps; times in seconds")
    print(f"{'N':>7} {'pieces':>7} " + " ".join(f"{k:>16}" for k in names))
    for n, p, t in zip(args.sizes, counts, rows):
        print(f"{n:>7} {p:>7} " + " ".join(f"{t[k]:>16.3f}" for k in names))
    if len(args.sizes) > 1:
        print(f"{'slope':>15} " + " ".join(f"{slope(args.sizes, [t[k] for t in rows]):>16.2f}" for k in names))
        print(f"{'(pieces)':>15} {slope(args.sizes, counts):>16.2f}  (growth exponent of the piece count)")

    Y = source(max(20000, args.sizes[-1]), seed=1)
    seg = segment(Y)
    sub = extract_subtrajectories(Y, seg.pieces(), FPS, settings.n_samples)
    X = sub.s.reshape(len(sub.s), -1)
    X = np.concatenate([X] * int(np.ceil(2000 / len(X))))[:2000]
    X = X + 1e-3 * np.random.default_rng(0).standard_normal(X.shape)    # no exact duplicates
    _, t_group = timed(group_subtrajectories, X, 12)

    fit20k = next((t["total fit"] for n, t in zip(args.sizes, rows) if n == 20000), None)
    sample20k = rows[-1]["sample 20000"]
    print("\ntargets:")
    if fit20k is not None:
        print(f"  fit of 20000 x {D}:             {fit20k:7.2f} s   (target <= 30 s): {verdict(fit20k <= 30)}")
    print(f"  grouping 2000 sub-trajectories: {t_group:7.2f} s   (target <= 10 s; "
          f"{X.shape[1]} values each): {verdict(t_group <= 10)}")
    print(f"  sampling 20000 frames:          {sample20k:7.2f} s   (target <= 5 s): {verdict(sample20k <= 5)}")


def verdict(met: bool) -> str:
    """PASS when a target is met, MISS when not."""
    return "PASS" if met else "MISS"


if __name__ == "__main__":
    main()

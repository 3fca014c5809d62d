"""The per-video evaluation: fit every generator, generate over seeds, score on training and held-out data.

Both the per-video template (``replicate/templates/behaviour_video.ipynb``) and ``replicate run`` call :func:`evaluate`; its
``results`` dict is the one ``results.json`` schema (documented in :func:`evaluate`).

Scores against the training trajectory are the paper's Table 1; they cannot tell learning from
copying. The held-out scores can: each generator is scored against data it was not trained on,

- a second take of the same behaviour, where there is one (the synthetic videos: take 2,
  tracked with take 1's AAM), the models being those fitted to the whole training trajectory;
- otherwise the last ``1 - train_share`` of the trajectory (40% by default), the models being
  refitted to the first ``train_share``.

Beside the generators, two references: on the training side, the second take scored against the
training trajectory (the agreement of two independent samples of the behaviour); on the held-out
side, the training recording itself scored against the held-out data (a generator that replays
its recording exactly).
"""

from __future__ import annotations

import time

import numpy as np

from . import measures
from .compare import Overlap
from .errors import InputError
from .pipeline import MODELS, fit_models, generate, score, significance

__all__ = ["evaluate", "miss_probabilities", "TRAIN_SHARE", "KINDS", "RARE"]

#: Share of the frames the models are trained on, for held-out scores without a second take.
TRAIN_SHARE = 0.6
KINDS = ("position", "speed")
#: A group the VLMM misses with at least this probability in a generated trajectory is rare.
RARE = 0.05


def miss_probabilities(vlmm, n_labels: int, n_sequences: int = 200, rng=None) -> np.ndarray:
    """Per label, the share of ``n_sequences`` label sequences of length ``n_labels``, drawn from
    ``vlmm`` from its root, that never contain it: ``(vlmm.n_labels_,) ndarray``.

    It tells a group that a generated trajectory is unlikely to visit (a few members, reached
    from a rare context) from one it should have visited."""
    rng = np.random.default_rng(rng)
    hit = np.zeros(vlmm.n_labels_)
    for _ in range(n_sequences):
        hit[np.unique(vlmm.sample(n_labels, rng=rng))] += 1
    return 1 - hit / n_sequences


def _summary(results: list[dict]) -> dict:
    """Scores over seeds: the first seed's µ ± σ, the µ of every seed, their spread, per-pair means."""
    out = {}
    for kind in KINDS:
        mus = np.array([r[kind].mu for r in results])
        out[kind] = {"mu": float(results[0][kind].mu), "sigma": float(results[0][kind].sigma),
                     "mu_seeds": mus.tolist(), "mean": float(mus.mean()),
                     "spread": float(mus.std(ddof=1)) if len(mus) > 1 else 0.0,
                     "per_pair_mean": np.mean([r[kind].per_pair for r in results], axis=0).tolist()}
    return out


def _table(scores: dict[str, list[dict]]) -> dict:
    """Summaries of every generator, with the paired test of ours against AR(2) on each kind
    (None without an AR(2))."""
    table = {m: _summary(r) for m, r in scores.items() if r}
    for kind in KINDS:
        if "ar2" not in table:
            table["ours"][kind]["p_vs_ar2"] = None
            continue
        pairs = scores["ours"][0][kind].pairs
        a = Overlap.from_pairs(np.array(table["ours"][kind]["per_pair_mean"]), pairs)
        b = Overlap.from_pairs(np.array(table["ar2"][kind]["per_pair_mean"]), pairs)
        table["ours"][kind]["p_vs_ar2"] = significance(a, b)
    return table


def _generate_and_score(models, train, targets: dict, n_seeds, seed, pairs, junction, fps=None):
    """Generate ``len(train)`` frames per seed from every model and score them against each target.

    With ``fps``, also the measures of the generated behaviour against ``train``: junctions,
    jitter, gestures and copying per seed, averaged over the seeds, and the spread
    (``dispersion_*``) of every seed's frames pooled. A mode whose spread comes from one rare
    excursion (a look-away) has it in some seeds' trajectories and not in others; the mean of
    per-seed ratios would be biased low (the mean of standard deviations is below the square
    root of the mean variance) and swing by 0.1-0.2 between seed sets on the real clips.
    """
    scores = {t: {m: [] for m in MODELS} for t in targets}
    per_seed: dict[str, list] = {}
    pooled: dict[str, list] = {m: [] for m in MODELS}
    first = None
    for k in range(n_seeds):
        gen = generate(models, train, len(train), seed + k, junction=junction)
        first = first or gen
        for m in MODELS:
            if m in gen:
                pooled[m].append(gen[m])
        for t, Y in targets.items():
            for m in MODELS:
                if m in gen:
                    scores[t][m].append(score(Y, gen[m], pairs=pairs))
        if fps is not None:
            for name, value in _measures(gen, train, fps).items():
                per_seed.setdefault(name, []).append(value)
    means = {k: np.mean(v, axis=0) for k, v in per_seed.items()}
    if fps is not None:
        means.update({f"dispersion_{m}": measures.dispersion(np.concatenate(Ys), train)
                      for m, Ys in pooled.items() if Ys})
    return scores, first, means


def _measures(gen: dict, Y: np.ndarray, fps: float) -> dict:
    """The claim measures of one seed's generated trajectories against the training ``Y``."""
    out = {"jump_ratio_ours": measures.junction_jumps(gen["ours"], gen["starts"])["ratio"],
           "jump_ratio_no_residuals": measures.junction_jumps(gen["ours_no_residuals"], gen["starts"])["ratio"],
           "jitter_ours": measures.high_frequency_ratio(gen["ours"], Y, fps),
           "jitter_ar2": measures.high_frequency_ratio(gen["ar2"], Y, fps),
           "swings_ours": measures.swing_rate(gen["ours"], fps, reference=Y),
           "swings_ar2": measures.swing_rate(gen["ar2"], fps, reference=Y),
           "memorisation_ours": measures.memorisation(gen["ours"], Y),
           "memorisation_ar2": measures.memorisation(gen["ar2"], Y)}
    return out


def evaluate(Y: np.ndarray, fps: float, *, reference: np.ndarray | None = None, n_seeds: int = 5,
             seed: int = 0, pairs: str = "upper", junction: str = "smooth", train_share: float = TRAIN_SHARE,
             **behaviour_params) -> tuple[dict, dict, dict]:
    """Fit, generate and score every generator on one trajectory, on training and held-out data.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
        The training trajectory.
    fps : float
    reference : (n_reference, d) ndarray, optional
        A second take of the same behaviour in the same model's parameters; without it the
        held-out data are the last ``1 - train_share`` of ``Y``.
    n_seeds : int
        Generated trajectories per generator (seeds ``seed, seed + 1, ...``).
    seed : int
    pairs : {"upper", "all"}
        Dimension pairs of the overlaps (:func:`replicate.compare.compare`).
    junction : {"smooth", "early", "linear", "condition", "none"}
        How our pieces meet (:meth:`replicate.behaviour.BehaviourModel.sample_pieces`).
    train_share : float
        For the split, in (0, 1).
    **behaviour_params
        Passed to :class:`replicate.behaviour.BehaviourModel`.

    Returns
    -------
    results : dict
        JSON-ready; the ``results.json`` schema:

        - ``frames``, ``fps``, ``d``;
        - ``params``: the behaviour model's settings as resolved from the data (``n_groups``,
          ``n_neighbours``, ``every``, ``p_min``, ``epsilon``, ``time_weight``) and the run's
          (``n_seeds``, ``seed``, ``pairs``, ``junction``);
        - ``heldout``: ``{"kind": "second take" | "split", "train_frames", "heldout_frames"}``,
          and ``note`` when AR(2) could not be fitted to the split's training part (unstable);
        - ``scores``: ``{"training": T, "heldout": T}``, where ``T[model][kind]`` holds ``mu``
          and ``sigma`` (first seed), ``mu_seeds``, ``mean`` and ``spread`` (over seeds),
          ``per_pair_mean``, and for ``ours`` ``p_vs_ar2`` (one-sided paired Wilcoxon test over
          pairs on the seed-averaged per-pair overlaps; None without AR(2)). ``model`` is one of
          :data:`replicate.pipeline.MODELS`, plus ``take2`` on the training side (where there
          is a second take) and ``replay`` on the held-out side (the training recording);
        - ``claims``: junction/within step ratios (``jump_ratio_ours``,
          ``jump_ratio_no_residuals``, and ``jump_ratio_training``: the training trajectory's own
          step into its node frames against its other steps, the level to compare with), jitter (``jitter_ours``, ``jitter_ar2``: acceleration
          power above 5 Hz against the training's) and swings per second (``swings_*``),
          averaged over the seeds;
        - ``memorisation``: share of generated frames within 0.05 training spreads of a training
          frame (``ours``, ``ar2``: averaged over the seeds; ``reference``: the held-out data),
          and ``singleton_pieces``: share of our first generated trajectory's pieces drawn from
          one-member groups;
        - ``dispersion``: per generator, the standard deviation of each of the first six modes
          against the training's, of every seed's frames pooled; and ``piece_weighted``, the
          training's own spread with every piece weighted equally against its frames'
          (:func:`replicate.measures.piece_weighted_spread`), what a group model that weighs its
          members equally can reach;
        - ``groups``: ``sizes`` (members per group), ``visited`` (groups our first generated
          trajectory uses), ``unvisited_share`` (the unvisited groups' share of the training
          pieces), ``p_unvisited`` (per group, the VLMM's probability that a label sequence as
          long as that trajectory's never draws it, by :func:`miss_probabilities`) and
          ``unexpected_unvisited`` (unvisited groups whose ``p_unvisited`` is under
          :data:`RARE`: missed although the VLMM says they should appear);
        - ``segmentation``: ``modes``, ``nodes``, ``pieces``; ``timings`` (seconds).
    models : dict
        Fitted to the whole ``Y`` (:func:`replicate.pipeline.fit_models`).
    generated : dict
        The first seed's trajectories of every generator (:func:`replicate.pipeline.generate`).
    """
    Y = np.asarray(Y, float)
    if not 0 < train_share < 1:
        raise InputError(f"train_share={train_share} must lie strictly between 0 and 1")
    timings = {}
    t = time.perf_counter()
    models = fit_models(Y, fps, **behaviour_params)
    timings["fit"] = time.perf_counter() - t
    t = time.perf_counter()
    targets = {"training": Y} if reference is None else {"training": Y, "heldout": np.asarray(reference, float)}
    scores, first, means = _generate_and_score(models, Y, targets, n_seeds, seed, pairs, junction, fps)
    if reference is None:
        n = int(round(train_share * len(Y)))
        train, held = Y[:n], Y[n:]
        split_models = fit_models(train, fps, require_stable_ar2=False, **behaviour_params)
        scores["heldout"] = _generate_and_score(split_models, train, {"heldout": held}, n_seeds, seed, pairs,
                                                junction)[0]["heldout"]
        heldout = {"kind": "split", "train_frames": n, "heldout_frames": len(held)}
        if "ar2" not in split_models:
            heldout["note"] = (f"the AR(2) fit to the first {n} frames is unstable (its simulation would "
                               "diverge), so AR(2) has no held-out score")
    else:
        train, held = Y, np.asarray(reference, float)
        heldout = {"kind": "second take", "train_frames": len(Y), "heldout_frames": len(held)}
        scores["training"]["take2"] = [score(Y, held, pairs=pairs)]
    scores["heldout"]["replay"] = [score(held, train, pairs=pairs)]
    timings["generate_and_score"] = time.perf_counter() - t

    bm = models["behaviour"]
    sizes = np.bincount(bm.labels_, minlength=bm.n_groups_)
    drawn = first["labels"][first["starts"]]
    visited = np.unique(drawn)
    unvisited = np.setdiff1d(np.arange(len(sizes)), visited)
    p_miss = miss_probabilities(bm.vlmm_, len(drawn), rng=seed)
    seg = bm.segmentation_
    results = {
        "frames": len(Y), "fps": float(fps), "d": Y.shape[1],
        "params": {"n_groups": bm.n_groups_, "n_neighbours": seg.n_neighbours, "every": seg.every,
                   "p_min": bm.vlmm_.p_min, "epsilon": bm.vlmm_.epsilon, "time_weight": bm.time_weight_,
                   "n_seeds": n_seeds, "seed": seed, "pairs": pairs, "junction": junction},
        "heldout": heldout,
        "scores": {side: _table(s) for side, s in scores.items()},
        "claims": {
            "jump_ratio_training": measures.junction_jumps(Y, bm.pieces_[:, 0])["ratio"],
            **{k: float(means[k]) for k in ("jump_ratio_ours", "jump_ratio_no_residuals", "jitter_ours",
                                            "jitter_ar2")},
            "swings_training": measures.swing_rate(Y, fps),
            "swings_ours": float(means["swings_ours"]), "swings_ar2": float(means["swings_ar2"])},
        "memorisation": {"ours": float(means["memorisation_ours"]), "ar2": float(means["memorisation_ar2"]),
                         "reference": measures.memorisation(held, train),
                         "singleton_pieces": float(np.mean(sizes[drawn] == 1))},
        "dispersion": {**{m: means[f"dispersion_{m}"].tolist() for m in MODELS},
                       "piece_weighted": measures.piece_weighted_spread(Y, bm.pieces_).tolist()},
        "groups": {"sizes": sizes.tolist(), "visited": len(visited),
                   "unvisited_share": float(sizes[unvisited].sum() / sizes.sum()),
                   "p_unvisited": p_miss.tolist(),
                   "unexpected_unvisited": [int(k) for k in unvisited if p_miss[k] < RARE]},
        "segmentation": {"modes": len(seg.modes), "nodes": len(seg.nodes), "pieces": len(bm.pieces_)},
        "timings": timings,
    }
    return results, models, first

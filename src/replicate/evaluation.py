"""The per-video evaluation: fit every generator, generate over seeds, score on training and held-out data.

Every per-video run (:func:`replicate.run.run_video`) calls :func:`evaluate`, and the sweep calls the
pieces it is made of (:func:`fit`, :func:`run_seed`, :func:`assemble`); its
:class:`~replicate.results.Evaluation` holds the one ``results.json`` schema (documented in
:func:`evaluate`).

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
from dataclasses import dataclass

import numpy as np

from . import findings, generators, measures
from .compare import Overlap, compare, paired_test
from .errors import InputError
from .generators import BASELINES, MODELS, TITLES, Fits, fit_models, generate
from .results import Evaluation

__all__ = ["evaluate", "fit", "fit_baselines", "run_seed", "assemble", "score_ours", "folds", "N_FOLDS", "leave_one_out", "Fitted", "miss_probabilities", "default_n_seeds", "TRAIN_SHARE", "MEASURED",
           "OVERLAPS", "RARE", "DISPERSION_MODES", "MIN_GENERATED_FRAMES", "SEED_RANGE"]

#: Share of the frames the models are trained on, for held-out scores without a second take.
TRAIN_SHARE = 0.6
#: Contiguous folds of :func:`folds`: train on two thirds, score on the third.
N_FOLDS = 3
OVERLAPS = ("position", "speed")
#: A group the VLMM misses with at least this probability in a generated trajectory is rare.
RARE = 0.05
#: Modes of the generated trajectories whose spread is compared with the training's (``dispersion``).
DISPERSION_MODES = 6
#: Generated frames per generator that the default number of seeds reaches (:func:`default_n_seeds`).
MIN_GENERATED_FRAMES = 20000
#: The default number of seeds lies in this range.
SEED_RANGE = (10, 50)


def default_n_seeds(n_frames: int) -> int:
    """Seeds, between 10 and 50, for at least :data:`MIN_GENERATED_FRAMES` generated frames.

    The verdicts (:mod:`replicate.findings`) rest on standard errors over the seeds, estimated
    from the seeds themselves: with 10 the estimate has 9 degrees of freedom, and a margin of 2
    of them is significant at 7.7% (two-sided) where 5 seeds would give 12%. A short video's
    scores vary more from seed to seed, and its seeds cost little, so it gets more: on V1 (317
    frames) the spread of mode 3 has a standard error of 0.05 with 19 seeds.

    Examples
    --------
    >>> default_n_seeds(317), default_n_seeds(1069), default_n_seeds(20000)
    (50, 19, 10)
    """
    return int(np.clip(-(-MIN_GENERATED_FRAMES // max(int(n_frames), 1)), *SEED_RANGE))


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
    for kind in OVERLAPS:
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
    for kind in OVERLAPS:
        if "ar2" not in table:
            table["ours"][kind]["p_vs_ar2"] = None
            continue
        pairs = scores["ours"][0][kind].pairs
        a = Overlap.from_pairs(np.array(table["ours"][kind]["per_pair_mean"]), pairs)
        b = Overlap.from_pairs(np.array(table["ar2"][kind]["per_pair_mean"]), pairs)
        table["ours"][kind]["p_vs_ar2"] = float(paired_test(a, b)[1])
    return table


@dataclass
class Fitted:
    """The generators of one trajectory and setting (:func:`fit`): what every seed draws from.

    Attributes
    ----------
    models : dict
        Fitted to the whole training trajectory (:func:`replicate.generators.fit_models`).
    split : dict or None
        Fitted to its first ``n_train`` frames, for held-out scores without a second take; None
        with one.
    n_train : int
        Training frames of the held-out comparison.
    seconds : float
        Time of the fits.
    """

    models: dict
    split: dict | None
    n_train: int
    seconds: float


def fit_baselines(Y: np.ndarray, fps: float, *, reference: np.ndarray | None = None,
                  train_share: float = TRAIN_SHARE) -> tuple[Fits, Fits | None]:
    """The baselines :func:`fit` needs (:func:`replicate.generators.fit_baselines`): fitted to
    ``Y``, and, without a ``reference``, to its first ``train_share``; None for that without one."""
    Y = np.asarray(Y, float)
    n = _train_frames(len(Y), train_share)
    split = None if reference is not None else generators.fit_baselines(Y[:n], fps, require_stable_ar2=False)
    return generators.fit_baselines(Y, fps), split


def _train_frames(n_frames: int, train_share: float) -> int:
    """The frames a split trains on: the first ``train_share`` of ``n_frames``, a share in (0, 1)."""
    if not 0 < train_share < 1:
        raise InputError(f"train_share={train_share} must lie strictly between 0 and 1")
    return int(round(train_share * n_frames))


def fit(Y: np.ndarray, fps: float, *, reference: np.ndarray | None = None, train_share: float = TRAIN_SHARE,
        baselines: tuple | None = None, **behaviour_params) -> Fitted:
    """Fit every generator to ``Y`` (and, without a ``reference``, to its first ``train_share``).

    Parameters
    ----------
    Y : (n_frames, d) ndarray
    fps : float
    reference : (n_reference, d) ndarray, optional
    train_share : float
        In (0, 1).
    baselines : tuple, optional
        :func:`fit_baselines` of the same ``Y``, ``reference`` and ``train_share``, fitted
        before: they do not depend on ``behaviour_params`` (a sweep's settings share them).
    **behaviour_params
        Passed to :class:`replicate.behaviour.BehaviourModel`.

    Returns
    -------
    Fitted
    """
    Y = np.asarray(Y, float)
    n_split = _train_frames(len(Y), train_share)       # a bad share is refused even where a reference leaves it unused
    n = len(Y) if reference is not None else n_split
    # refused before any fit, naming the part that is short: the whole fit could fail first, on
    # what mean shift cannot find in so few frames
    if reference is None:
        generators.require_frames(Y[:n], behaviour_params.get("n_groups"),
                                  what=f"the held-out split's training part, the first {train_share:.0%} of the {len(Y)} frames,")
    t = time.perf_counter()
    whole, part = baselines or (None, None)
    models = fit_models(Y, fps, baselines=whole, **behaviour_params)
    split = None
    if reference is None:
        split = fit_models(Y[:n], fps, require_stable_ar2=False, baselines=part, **behaviour_params)
    return Fitted(models, split, n, time.perf_counter() - t)


def run_seed(fitted: Fitted, Y: np.ndarray, fps: float, seed: int, *, reference: np.ndarray | None = None,
             pairs: str = "upper", junction: str = "smooth") -> tuple[dict, dict]:
    """Generate ``len(Y)`` frames from every generator with one seed and score them.

    Parameters
    ----------
    fitted : Fitted
        From :func:`fit` on the same ``Y`` and ``reference``.
    Y : (n_frames, d) ndarray
        The training trajectory.
    fps : float
    seed : int
    reference : (n_reference, d) ndarray, optional
    pairs, junction :
        As in :func:`evaluate`.

    Returns
    -------
    record : dict
        What :func:`assemble` needs of this seed: ``seed``; ``scores[side][model]``, the
        overlaps (``{"position": Overlap, "speed": Overlap}``) of each generator fitted
        (``side`` "training", and "heldout": against the second take, or from the split's
        models against the held-out part); ``measures``, the claim measures of this seed's
        trajectories against ``Y`` (:func:`_measures`); ``modes[model]``, the first
        :data:`DISPERSION_MODES` columns of each generated ``(n_frames, d)`` trajectory, pooled
        over seeds for the dispersion; ``drawn``, the group of each generated piece of ours.
    generated : dict
        This seed's trajectories (:func:`replicate.generators.generate`).
    """
    Y = np.asarray(Y, float)
    targets = {"training": Y} if reference is None else {"training": Y, "heldout": np.asarray(reference, float)}
    gen = generate(fitted.models, len(Y), seed, junction=junction)
    scores = {t: {m: compare(T, gen[m], pairs=pairs) for m in MODELS if m in gen} for t, T in targets.items()}
    if fitted.split is not None:
        train, held = Y[:fitted.n_train], Y[fitted.n_train:]
        split = generate(fitted.split, len(train), seed, junction=junction)
        scores["heldout"] = {m: compare(held, split[m], pairs=pairs) for m in MODELS if m in split}
    record = {"seed": seed, "scores": scores, "measures": _measures(gen, Y, fps),
              "modes": {m: gen[m][:, :DISPERSION_MODES] for m in MODELS if m in gen},
              "drawn": gen["labels"][gen["starts"]]}
    return record, gen


#: The measures of :func:`run_seed` taken on ours and every baseline generated: ``MEASURE_GENERATOR``.
MEASURED = ("jitter", "swings", "memorisation")


def _measures(gen: dict, Y: np.ndarray, fps: float) -> dict:
    """The claim measures of one seed's generated trajectories against the training ``Y``:
    junction/within step ratios of ours (``jump_ratio_ours``, ``jump_ratio_no_residuals``), and
    :data:`MEASURED` of ours and every baseline (``jitter_ar2``, ...)."""
    out = {"jump_ratio_ours": measures.junction_jumps(gen["ours"], gen["starts"])["ratio"],
           "jump_ratio_no_residuals": measures.junction_jumps(gen["ours_no_residuals"], gen["starts"])["ratio"]}
    for m in ("ours", *BASELINES):
        if m in gen:
            out.update({f"jitter_{m}": measures.high_frequency_ratio(gen[m], Y, fps),
                        f"swings_{m}": measures.swing_rate(gen[m], fps, reference=Y),
                        f"memorisation_{m}": measures.memorisation(gen[m], Y)})
    return out


def evaluate(Y: np.ndarray, fps: float, *, reference: np.ndarray | None = None, n_seeds: int | None = None,
             seed: int = 0, pairs: str = "upper", junction: str = "smooth", train_share: float = TRAIN_SHARE,
             **behaviour_params) -> tuple[Evaluation, dict, dict]:
    """Fit, generate and score every generator on one trajectory, on training and held-out data.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
        The training trajectory.
    fps : float
    reference : (n_reference, d) ndarray, optional
        A second take of the same behaviour in the same model's parameters; without it the
        held-out data are the last ``1 - train_share`` of ``Y``.
    n_seeds : int, optional
        Generated trajectories per generator (seeds ``seed, seed + 1, ...``); default
        :func:`default_n_seeds` of the trajectory's length.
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
    results : Evaluation
        Of the ``results.json`` schema (its ``data``):

        - ``frames``, ``fps``, ``d``;
        - ``params``: the behaviour model's settings as resolved from the data (``n_groups``,
          ``n_neighbours``, ``every``, ``p_min``, ``epsilon``, ``time_weight``, ``timing_floor``,
          ``group_density``) and the run's
          (``n_seeds``, ``seed``, ``pairs``, ``junction``);
        - ``heldout``: ``{"kind": "second take" | "split", "train_frames", "heldout_frames"}``,
          and ``note`` when a baseline was left out of the split's fit (unstable, or not fittable);
        - ``scores``: ``{"training": T, "heldout": T}``, where ``T[model][kind]`` holds ``mu``
          and ``sigma`` (first seed), ``mu_seeds``, ``mean`` and ``spread`` (over seeds),
          ``per_pair_mean``, and for ``ours`` ``p_vs_ar2`` (one-sided paired Wilcoxon test over
          pairs on the seed-averaged per-pair overlaps; None without AR(2)). ``model`` is one of
          :data:`replicate.generators.MODELS`, plus ``take2`` on the training side (where there
          is a second take) and ``replay`` on the held-out side (the training recording);
        - ``claims``: junction/within step ratios (``jump_ratio_ours``,
          ``jump_ratio_no_residuals``, and ``jump_ratio_training``: the training trajectory's own
          step into its node frames against its other steps, the level to compare with), jitter (``jitter_ours``, ``jitter_ar2``: acceleration
          power above 5 Hz against the training's, of ours and of every baseline; ``jitter_reference``: the held-out data's) and swings per second (``swings_*``),
          averaged over the seeds;
        - ``memorisation``: share of generated frames within 0.05 training spreads of a training
          frame (ours and every baseline, by name: averaged over the seeds; ``reference``: the held-out data),
          and ``singleton_pieces``: share of our generated pieces drawn from
          one-member groups (averaged over the seeds);
        - ``dispersion``: per generator, the standard deviation of each of the first six modes
          against the training's, of every seed's frames pooled; and ``piece_weighted``, the
          training's own spread with every piece weighted equally against its frames'
          (:func:`replicate.measures.piece_weighted_spread`), what a group model that weighs its
          members equally can reach; and ``reference``, the held-out data's spread against the
          training data's, how far two samples of the behaviour differ;
        - ``groups``: ``sizes`` (members per group), ``densities`` (what each group draws from,
          :class:`replicate.behaviour.groups.GroupModel`), ``visited`` (groups our first generated
          trajectory uses), ``unvisited_share`` (the unvisited groups' share of the training
          pieces), ``p_unvisited`` (per group, the VLMM's probability that a label sequence as
          long as that trajectory's never draws it, by :func:`miss_probabilities`) and
          ``unexpected_unvisited`` (unvisited groups whose ``p_unvisited`` is under
          :data:`RARE`: missed although the VLMM says they should appear), and ``bands``,
          ``{"training" | "split": {"band": Hz, "checks": [[band, power, se], ...]}}``, the
          frequencies each fit's groups model (0: every one) and the fit's checks of them
          (``BehaviourModel.group_band_``, ``high_frequency_checks_``);
        - ``dispersion_se``: per generator, the jackknife standard error over seeds of its
          ``dispersion`` (:func:`replicate.measures.dispersion_se`);
        - ``per_seed``: every seed's value of the seeded ``claims`` and ``memorisation`` measures
          (keys as in those, ``memorisation_`` prefixed), from which
          :func:`replicate.findings.cells` takes their standard errors;
        - ``baselines``: ``{"training" | "split": {name: settings}}``, what each baseline's fit
          chose from the data (VAR's order and its cap, the video textures' temperature, ...);
          ``left_out``: ``{"training" | "split": {name: why}}`` for the baselines left out;
        - ``segmentation``: ``modes``, ``nodes``, ``pieces``; ``timings`` (seconds);
        - ``findings``: the verdict on every claim, ``{claim: {"claim", "margin", "se",
          "verdict", "detail"}}`` (:func:`replicate.findings.findings`).
    models : dict
        Fitted to the whole ``Y`` (:func:`replicate.generators.fit_models`).
    generated : dict
        The first seed's trajectories of every generator (:func:`replicate.generators.generate`).
    """
    fitted = fit(Y, fps, reference=reference, train_share=train_share, **behaviour_params)
    n_seeds = default_n_seeds(len(Y)) if n_seeds is None else n_seeds
    t = time.perf_counter()
    records, first = [], None
    for k in range(n_seeds):
        record, gen = run_seed(fitted, Y, fps, seed + k, reference=reference, pairs=pairs, junction=junction)
        records.append(record)
        first = first or gen
    results = assemble(fitted, Y, fps, records, reference=reference, seed=seed, pairs=pairs, junction=junction)
    timings = {"fit": fitted.seconds, "generate_and_score": time.perf_counter() - t}
    return results.with_run(timings=timings), fitted.models, first


def assemble(fitted: Fitted, Y: np.ndarray, fps: float, records: list[dict], *,
             reference: np.ndarray | None = None, seed: int = 0, pairs: str = "upper",
             junction: str = "smooth") -> Evaluation:
    """The results of :func:`evaluate` (without ``timings``) from the fits and every seed's record.

    Parameters
    ----------
    fitted : Fitted
        From :func:`fit`.
    Y : (n_frames, d) ndarray
    fps : float
    records : list of dict
        :func:`run_seed`'s records of seeds ``seed, seed + 1, ...``, in that order.
    reference : (n_reference, d) ndarray, optional
    seed, pairs, junction :
        As given to :func:`evaluate` (``seed`` is the first seed).

    Returns
    -------
    Evaluation
        The ``results.json`` schema of :func:`evaluate`, but ``timings``.
    """
    Y = np.asarray(Y, float)
    scores = {side: {m: [r["scores"][side][m] for r in records if m in r["scores"][side]] for m in MODELS}
              for side in ("training", "heldout")}
    if fitted.split is None:
        train, held = Y, np.asarray(reference, float)
        heldout = {"kind": "second take", "train_frames": len(Y), "heldout_frames": len(held)}
        scores["training"]["take2"] = [compare(Y, held, pairs=pairs)]
    else:
        n = fitted.n_train
        train, held = Y[:n], Y[n:]
        heldout = {"kind": "split", "train_frames": n, "heldout_frames": len(held)}
        if fitted.split.left_out:
            heldout["note"] = "; ".join(f"{TITLES[m]} has no held-out score: fitted to the first {n} frames, {why}"
                                        for m, why in fitted.split.left_out.items())
    scores["heldout"]["replay"] = [compare(held, train, pairs=pairs)]
    bm = fitted.models["ours"]
    sizes = np.bincount(bm.labels_, minlength=bm.n_groups_)
    per_seed = {k: [float(r["measures"][k]) for r in records] for k in records[0]["measures"]}
    per_seed["memorisation_singleton_pieces"] = [float(np.mean(sizes[np.asarray(r["drawn"])] == 1)) for r in records]
    means = {k: float(np.mean(v)) for k, v in per_seed.items()}
    generated = [m for m in MODELS if m in records[0]["modes"]]
    means.update({f"dispersion_{m}": measures.dispersion(np.concatenate([r["modes"][m] for r in records]), Y)
                  for m in generated})
    n_seeds = len(records)
    drawn = np.asarray(records[0]["drawn"])
    visited = np.unique(drawn)
    unvisited = np.setdiff1d(np.arange(len(sizes)), visited)
    p_miss = miss_probabilities(bm.vlmm_, len(drawn), rng=seed)
    seg = bm.segmentation_
    fits = {side: m for side, m in (("training", fitted.models), ("split", fitted.split)) if m is not None}
    results = {
        "frames": len(Y), "fps": float(fps), "d": Y.shape[1],
        "params": {"n_groups": bm.n_groups_, "n_neighbours": seg.n_neighbours, "every": seg.every,
                   "p_min": bm.vlmm_.p_min, "epsilon": bm.vlmm_.epsilon, "time_weight": bm.time_weight_,
                   "timing_floor": bm.timing_floor_, "group_density": bm.group_density,
                   "n_seeds": n_seeds, "seed": seed, "pairs": pairs, "junction": junction},
        "heldout": heldout,
        "scores": {side: _table(s) for side, s in scores.items()},
        "claims": {
            "jump_ratio_training": measures.junction_jumps(Y, bm.pieces_[:, 0])["ratio"],
            **{k: means[k] for k in means if k.startswith(("jump_ratio_", "jitter_"))},
            "jitter_reference": measures.high_frequency_ratio(held, train, fps),
            "swings_training": measures.swing_rate(Y, fps),
            **{k: means[k] for k in means if k.startswith("swings_")}},
        "memorisation": {**{k.removeprefix("memorisation_"): means[k] for k in means if k.startswith("memorisation_")
                            and k != "memorisation_singleton_pieces"},
                         "reference": measures.memorisation(held, train),
                         "singleton_pieces": means["memorisation_singleton_pieces"]},
        "baselines": {side: {m: g.settings() for m, g in models.items() if m in BASELINES} for side, models in fits.items()},
        "left_out": {side: dict(models.left_out) for side, models in fits.items()},
        "dispersion": {**{m: means[f"dispersion_{m}"].tolist() for m in generated},
                       "piece_weighted": measures.piece_weighted_spread(Y, bm.pieces_).tolist(),
                       "reference": measures.dispersion(held, train).tolist()},
        "dispersion_se": {m: measures.dispersion_se([r["modes"][m] for r in records], Y).tolist() for m in generated},
        "per_seed": per_seed,
        "groups": {"sizes": sizes.tolist(), "densities": [g.density for g in bm.groups_], "visited": len(visited),
                   "unvisited_share": float(sizes[unvisited].sum() / sizes.sum()),
                   "p_unvisited": p_miss.tolist(),
                   "unexpected_unvisited": [int(k) for k in unvisited if p_miss[k] < RARE],
                   "bands": {side: {"band": models["ours"].group_band_,
                                    "checks": [[b, *c] for b, c in models["ours"].high_frequency_checks_.items()]}
                             for side, models in fits.items()}},
        "segmentation": {"modes": len(seg.modes), "nodes": len(seg.nodes), "pieces": len(bm.pieces_)},
    }
    results["findings"] = {k: f.to_dict() for k, f in findings.findings(results).items()}
    return Evaluation(results)


def folds(Y: np.ndarray, fps: float, *, n_folds: int = N_FOLDS, n_seeds: int = 3, seed: int = 0,
          pairs: str = "upper", junction: str = "smooth", **behaviour_params) -> dict:
    """Held-out scores over contiguous folds: every generator trained on all folds but one
    (concatenated as separate sequences) and scored against the one left out, each in turn.

    One 60/40 split scores the clip's end only, and a clip whose behaviour changes over time
    can favour one generator there by chance; the spread over folds shows how much the held-out
    scores depend on which part is held out.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
    fps : float
    n_folds : int
        At least 2; each fold needs enough frames for the models of the others.
    n_seeds, seed, pairs, junction :
        As in :func:`evaluate`; each fold generates as many frames as it trains on.
    **behaviour_params
        Passed to :class:`replicate.behaviour.BehaviourModel`.

    Returns
    -------
    dict
        ``folds``: per fold, ``frames`` (its first and one-past-last frame), ``scores``
        (``{model: {kind: mean µ over the seeds}}`` for :data:`~replicate.generators.MODELS`
        fitted, and ``replay``, the training frames themselves) and ``note`` where a baseline
        is left out (:class:`~replicate.generators.Fits`); ``summary``: ``{model: {kind: {"mean", "spread", "folds"}}}``
        over the folds that score the model (``spread`` the standard deviation, ``ddof=1``),
        with ``ours - ar2`` for the folds that score both; ``n_folds``, ``n_seeds``, ``seed``.
    """
    Y = np.asarray(Y, float)
    if int(n_folds) != n_folds or n_folds < 2:
        raise InputError(f"n_folds={n_folds} must be an integer of at least 2")
    bounds = np.linspace(0, len(Y), int(n_folds) + 1).round().astype(int)
    out = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        train, held = np.concatenate([Y[:a], Y[b:]]), Y[a:b]
        lengths = [n for n in (a, len(Y) - b) if n > 0]
        try:
            models = fit_models(train, fps, require_stable_ar2=False, lengths=lengths, **behaviour_params)
        except InputError as err:
            raise InputError(f"fold of frames {a}-{b}: {err}") from None
        gens = [generate(models, len(train), seed + k, junction=junction) for k in range(n_seeds)]
        scored = {m: [compare(held, g[m], pairs=pairs) for g in gens] for m in MODELS if m in gens[0]}
        scores = {m: {kind: float(np.mean([c[kind].mu for c in cs])) for kind in OVERLAPS} for m, cs in scored.items()}
        replay = compare(held, train, pairs=pairs)
        scores["replay"] = {kind: replay[kind].mu for kind in OVERLAPS}
        fold = {"frames": [int(a), int(b)], "scores": scores}
        if models.left_out:
            fold["note"] = "; ".join(f"{TITLES[m]} has no score here: fitted to the other {len(train)} frames, {why}"
                                     for m, why in models.left_out.items())
        out.append(fold)
    rows = {m: {kind: [f["scores"][m][kind] for f in out if m in f["scores"]] for kind in OVERLAPS}
            for m in [*MODELS, "replay"]}
    rows["ours - ar2"] = {kind: [f["scores"]["ours"][kind] - f["scores"]["ar2"][kind] for f in out
                                 if "ar2" in f["scores"]] for kind in OVERLAPS}
    summary = {m: {kind: {"mean": float(np.mean(v)), "spread": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0,
                          "folds": len(v)} for kind, v in r.items() if v} for m, r in rows.items()}
    return {"folds": out, "summary": {m: r for m, r in summary.items() if r},
            "n_folds": int(n_folds), "n_seeds": int(n_seeds), "seed": int(seed)}


def leave_one_out(videos: dict, setting: str, values: dict, *, n_seeds: int = 3, seed: int = 0) -> dict:
    """Choose a setting on all videos but one and check the choice on the one left out, each in turn.

    A default chosen because it does best on the book's videos may only fit them. Here every
    candidate value is scored on every video (held out: :func:`score_ours`, the mean of its
    position and speed overlaps), the value with the best mean over the *other* videos is
    chosen for each video, and its score there is set beside the default's and the best value's.

    Parameters
    ----------
    videos : dict
        ``{name: (Y, fps, reference)}``: the training trajectory, its frame rate and its
        held-out data.
    setting : str
        A keyword of :class:`replicate.behaviour.BehaviourModel`.
    values : dict
        ``{title: value}``: the candidates, the default among them (value None: chosen from the data).
    n_seeds, seed :
        As in :func:`score_ours`.

    Returns
    -------
    dict
        ``scores``: ``{title: {video: held-out score}}`` (None where the value cannot be fitted);
        ``left_out``: per video, ``{"chosen": title, "chosen_score", "default_score", "best":
        title, "best_score"}``, the default being the value None.
    """
    if len(videos) < 2:
        raise InputError(f"{len(videos)} video(s): leaving one out needs at least 2")
    defaults = [t for t, v in values.items() if v is None]
    if len(defaults) != 1:
        raise InputError(f"values must hold exactly one default (value None), got {len(defaults)}")
    scores = {}
    for title, value in values.items():
        scores[title] = {}
        for name, (Y, fps, reference) in videos.items():
            try:
                s = score_ours(Y, fps, reference, n_seeds=n_seeds, seed=seed,
                               **({} if value is None else {setting: value}))
            except ValueError:                  # the value cannot be fitted to this video
                scores[title][name] = None
                continue
            scores[title][name] = float(np.mean([s["heldout"][kind] for kind in OVERLAPS]))
    left_out = {}
    for name in videos:
        others = {t: [v for n, v in row.items() if n != name] for t, row in scores.items()}
        usable = [t for t, v in others.items() if None not in v and scores[t][name] is not None]
        chosen = max(usable, key=lambda t: np.mean(others[t]))
        best = max(usable, key=lambda t: scores[t][name])
        left_out[name] = {"chosen": chosen, "chosen_score": scores[chosen][name],
                          "default_score": scores[defaults[0]][name], "best": best, "best_score": scores[best][name]}
    return {"scores": scores, "left_out": left_out}


def score_ours(Y: np.ndarray, fps: float, reference: np.ndarray, *, n_seeds: int = 3, seed: int = 0,
               junction: str = "smooth", pairs: str = "upper", **behaviour_params) -> dict:
    """Our model alone, fitted with ``behaviour_params``, scored quickly: a setting's effect at a glance.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
        The training trajectory.
    fps : float
    reference : (n_reference, d) ndarray
        Held-out data (a second take).
    n_seeds, seed, junction, pairs :
        As in :func:`evaluate`.
    **behaviour_params
        Passed to :class:`replicate.behaviour.BehaviourModel`.

    Returns
    -------
    dict
        ``model`` (the fitted :class:`~replicate.behaviour.BehaviourModel`), and ``training`` and
        ``heldout``: ``{kind: mean µ over the seeds}`` for each of :data:`OVERLAPS`.

    Raises
    ------
    ValueError
        Where the setting cannot be fitted to ``Y`` (too many groups for its pieces, ...).
    """
    from .behaviour import BehaviourModel

    model = BehaviourModel(**behaviour_params).fit(Y, fps)
    generated = [model.sample_pieces(len(Y), rng=seed + k, junction=junction)[0] for k in range(n_seeds)]
    out = {"model": model}
    for side, target in (("training", Y), ("heldout", reference)):
        scores = [compare(target, g, pairs=pairs) for g in generated]
        out[side] = {kind: float(np.mean([s[kind].mu for s in scores])) for kind in OVERLAPS}
    return out


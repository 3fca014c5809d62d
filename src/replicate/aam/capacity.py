"""Choosing the appearance model's capacity by validation on the annotated frames themselves.

The kept variance of the shape, texture and combined models and the number of texture samples
decide what the model can represent. Fixed 98% defaults suit the nearly linear synthetic face;
on a real face (dlib's landmarks) they may keep too little, or model the annotator's noise.
:func:`select_capacity` holds out every fifth annotated frame, builds the model from the others
with each candidate setting, fits the held-out frames from a displaced start, and keeps the
setting of lowest mean point error within a cost budget.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..procrustes import align_similarity, apply_similarity, invert_similarity
from .diagnostics import landmark_errors
from .fitter import AAMFitter
from .model import AAM, TrainingFrames

__all__ = ["CapacityResult", "select_capacity", "shape_floor", "describe", "curve_row", "DEFAULTS", "MIN_FRAMES", "COST_BUDGET"]

#: The AAM's default capacity (its constructor's).
DEFAULTS = {"shape_variance": 0.98, "texture_variance": 0.98, "combined_variance": 0.98, "n_pixels": 3000}
#: A candidate replaces the setting of the step before only if its mean error is lower by more
#: than this share: on 30 held-out frames of the real clips, settings within a few percent of
#: each other swap places with the frames held out.
MARGIN = 0.05
#: Annotated frames needed to validate: every fifth is held out, so at least 2 held out.
MIN_FRAMES = 10
#: A candidate may cost at most this many times the default's work per search iteration
#: (tracking at least 0.8 times the default's frames/s at the same iterations per frame; a
#: better model does not need more of them).
COST_BUDGET = 1.25
#: A residual evaluation's cost per texture sample, in parameters: the warp, the sampling and
#: the normalisation cost about as much as 20 parameters' share of the position and update
#: products. Tracking 400 frames at 3000 samples, frames/s fell to 0.86, 0.57 (dialog: 30 and 53
#: parameters against 20) and 0.82, 0.56 (cap12_edit: 71 and 114 against 54) of the default's,
#: where this count predicts 0.80, 0.55, 0.81 and 0.55.
SEARCH_OVERHEAD = 20
#: Alternations of pose and shape fitting in :func:`shape_floor` (it converges in a few).
FLOOR_ITERATIONS = 10
#: Held-out frames start displaced by this share of the face's width, in x and y.
DISPLACEMENT = 0.05
#: Frames the candidates' fitters are trained on (evenly spread over the training frames): the
#: update matrix is an average over frames, and this keeps a candidate to a second or two.
TRAIN_FRAMES = 40
#: The coordinate-wise search: the shape and combined models' kept variance together (a shape
#: mode the combined model then drops cannot help), then the texture model's, then the combined
#: model's alone, then the texture samples, each at the best of the steps before.
SHAPE_LEVELS = (0.95, 0.98, 0.99, 0.995, 0.999)
TEXTURE_LEVELS = (0.95, 0.98, 0.99)
COMBINED_LEVELS = (0.95, 0.98, 0.99, 0.995)
PIXELS = (1500, 3000, 6000)


@dataclass
class CapacityResult:
    """The outcome of :func:`select_capacity`.

    Attributes
    ----------
    settings : dict
        The chosen :class:`AAM` settings (``shape_variance``, ``texture_variance``,
        ``combined_variance``, ``n_pixels``).
    curve : list of dict
        One row per candidate tried, in order: its settings, ``shape_modes`` and ``n_params`` (of
        the model built on the frames not held out),
        ``error_mean``, ``error_p95``, ``error_max`` (fractions of the inter-ocular distance;
        None beyond the budget, where the candidate is not fitted),
        ``floor_mean`` (the shape model's own reconstruction of the held-out landmarks),
        ``cost`` (work per search iteration relative to the default's) and ``within_budget``.
    n_train, n_heldout : int
        Annotated frames used to build and to validate.
    note : str or None
        Why the defaults were kept without validating, when they were.
    """

    settings: dict
    curve: list = field(default_factory=list)
    n_train: int = 0
    n_heldout: int = 0
    note: str | None = None

    @property
    def chosen(self) -> dict | None:
        """The curve's row of the chosen settings (None without validation)."""
        return self._row(self.settings)

    @property
    def default(self) -> dict | None:
        """The curve's row of :data:`DEFAULTS` (None without validation)."""
        return self._row(DEFAULTS)

    def _row(self, settings: dict) -> dict | None:
        i = curve_row(self.curve, settings)
        return None if i is None else self.curve[i]

    def to_dict(self) -> dict:
        """JSON-ready."""
        return asdict(self)


def curve_row(curve: list, settings: dict) -> int | None:
    """Index of the row of ``curve`` (:attr:`CapacityResult.curve`) tried with ``settings``."""
    return next((i for i, r in enumerate(curve) if all(r[k] == v for k, v in settings.items())), None)


def shape_floor(model: AAM, shapes: np.ndarray) -> np.ndarray:
    """Error of the shape model's own reconstruction of ``shapes`` ``(n, n_points, 2)``: the pose
    and the shape parameters are fitted to each in turn (:data:`FLOOR_ITERATIONS` times) and the
    reconstruction placed back; ``(n,)`` fractions of the inter-ocular distance (see
    :func:`landmark_errors`). A search of the model's landmarks cannot do better."""
    shapes = np.asarray(shapes, float)
    out = []
    pca = model.shape_pca_
    for s in shapes:
        # pose and shape parameters fitted together: align to the reconstruction, project, repeat
        recon = model.mean_shape_
        for _ in range(FLOOR_ITERATIONS):
            to_model = align_similarity(s, recon)
            recon = pca.inverse_transform(pca.transform(apply_similarity(to_model, s).reshape(-1))).reshape(-1, 2)
        out.append(apply_similarity(invert_similarity(to_model), recon))
    return landmark_errors(np.stack(out), shapes)


def _displaced_starts(model: AAM, shapes: np.ndarray) -> list[np.ndarray]:
    """Starting similarities: each true pose moved by :data:`DISPLACEMENT` of the face width,
    in a direction that turns by a quarter from one frame to the next (deterministic)."""
    starts = []
    for i, s in enumerate(shapes):
        T = align_similarity(model.mean_shape_, s)
        angle = np.pi / 4 + i * np.pi / 2
        T[:, 2] += DISPLACEMENT * np.ptp(s[:, 0]) * np.array([np.cos(angle), np.sin(angle)]) * np.sqrt(2)
        starts.append(T)
    return starts


def _evaluate(settings: dict, train: TrainingFrames, heldout, budget: float | None = None) -> dict:
    """Build with ``settings`` on ``train``, fit ``heldout`` (grey frames as :meth:`AAM.prepare`
    returns them, shapes) from displaced starts; a model whose work per search iteration exceeds
    ``budget`` cannot be chosen, and is not fitted (its errors are None)."""
    model = AAM(**settings).fit_frames(train, colour=False)
    h_grey, h_shapes = heldout
    row = {**settings, "shape_modes": model.shape_pca_.n_components_, "n_params": model.n_params,
           "error_mean": None, "error_p95": None, "error_max": None,
           "floor_mean": float(shape_floor(model, h_shapes).mean()),
           "work": float(model.frame_.n_samples * (model.n_params + SEARCH_OVERHEAD))}
    if budget is not None and row["work"] > budget:
        return row
    n = len(train.shapes)
    pick = np.unique(np.linspace(0, n - 1, min(TRAIN_FRAMES, n)).round().astype(int))
    fitter = AAMFitter(model).train([train.grey[i] for i in pick], train.shapes[pick], prepared=True)
    fitted = [fitter.search(grey, np.zeros(model.n_params), T0).shape
              for grey, T0 in zip(h_grey, _displaced_starts(model, h_shapes))]
    err = landmark_errors(np.stack(fitted), h_shapes)
    return {**row, "error_mean": float(err.mean()), "error_p95": float(np.percentile(err, 95)),
            "error_max": float(err.max())}


def select_capacity(images, shapes, names=None, progress: bool = False) -> CapacityResult:
    """Pick the AAM's capacity by validation on its annotated frames.

    Every fifth annotated frame (from the third on) is held out; frame 0 always trains, since
    tracking starts from it. For each candidate, the model is built from the other frames, its
    fitter trained on up to :data:`TRAIN_FRAMES` of them, and each held-out frame is fitted from
    the mean appearance at its true pose displaced by :data:`DISPLACEMENT` of the face width.
    The search is coordinate-wise over :data:`SHAPE_LEVELS` (shape and combined variance
    together), :data:`TEXTURE_LEVELS`, :data:`COMBINED_LEVELS` and :data:`PIXELS`, each step
    keeping the lowest mean error among the
    candidates whose work per search iteration (texture samples × (parameters +
    :data:`SEARCH_OVERHEAD`)) is within :data:`COST_BUDGET` of the default's (the others cannot
    be chosen, and are built but not fitted); a candidate replaces the setting of the step before only if its mean error is lower by more
    than :data:`MARGIN`. Work is counted, not timed, so that the choice is the same on every
    machine and run.

    Parameters
    ----------
    images : sequence of (height, width[, 3]) uint8 ndarray
        The annotated frames.
    shapes : (n_images, n_points, 2) ndarray
    names : sequence of str, optional
        Names of the frames (their ``.pts`` files) for error messages, as in :meth:`AAM.fit`.
    progress : bool
        A progress bar over the candidates.

    Returns
    -------
    CapacityResult
        With fewer than :data:`MIN_FRAMES` annotated frames, the defaults and a note.
    """
    shapes = np.asarray(shapes, float)
    n = len(shapes)
    if n < MIN_FRAMES:
        return CapacityResult(dict(DEFAULTS), note=(
            f"{n} annotated frames are too few to validate the model's capacity (at least {MIN_FRAMES} "
            f"are needed, every fifth held out); the defaults are used"))
    held = np.zeros(n, bool)
    held[2::5] = True
    names = [f"training image {i}" for i in range(n)] if names is None else list(names)
    # what every candidate shares is computed once: the training frames' alignment, grey levels
    # and decompositions (per texture sample count), the held-out frames' grey levels
    # (the candidates keep the AAM's default smoothing)
    prepare = AAM().prepare
    train = TrainingFrames([images[i] for i in np.flatnonzero(~held)], shapes[~held],
                           [names[i] for i in np.flatnonzero(~held)], smoothing=AAM().smoothing)
    heldout = ([prepare(images[i]) for i in np.flatnonzero(held)], shapes[held])
    rows: dict[tuple, dict] = {}

    def run(settings):
        key = tuple(settings[k] for k in DEFAULTS)
        if key not in rows:
            # the defaults first: their work sets the budget
            budget = None if settings == DEFAULTS else COST_BUDGET * run(DEFAULTS)["work"]
            rows[key] = _evaluate(settings, train, heldout, budget)
        return rows[key]

    def best(incumbent, candidates):
        budget = COST_BUDGET * run(DEFAULTS)["work"]
        allowed = [r for r in map(run, candidates) if r["work"] <= budget]
        chosen = run(incumbent)
        challenger = min(allowed, key=lambda r: r["error_mean"], default=chosen)
        if challenger["error_mean"] < (1 - MARGIN) * chosen["error_mean"]:
            chosen = challenger
        return {k: chosen[k] for k in DEFAULTS}

    from tqdm.auto import tqdm

    steps = [lambda s: [{**s, "shape_variance": v, "combined_variance": v} for v in SHAPE_LEVELS],
             lambda s: [{**s, "texture_variance": v} for v in TEXTURE_LEVELS],
             lambda s: [{**s, "combined_variance": v} for v in COMBINED_LEVELS],
             lambda s: [{**s, "n_pixels": p} for p in PIXELS]]
    settings = dict(DEFAULTS)
    with tqdm(steps, desc="capacity", unit="step", disable=not progress) as bar:
        for step in bar:
            settings = best(settings, step(settings))
    default_work = run(DEFAULTS)["work"]
    curve = []
    for r in rows.values():
        cost = r.pop("work") / default_work
        curve.append({**r, "cost": cost, "within_budget": bool(cost <= COST_BUDGET)})
    return CapacityResult(settings, curve, n_train=int((~held).sum()), n_heldout=int(held.sum()))


def describe(model: AAM) -> str:
    """One sentence on how ``model``'s capacity was chosen (its ``capacity_``, see
    :func:`replicate.aam.build_from_annotations`), with its own parameter count: a candidate's
    in :attr:`CapacityResult.curve` is that of the model built on the frames not held out."""
    capacity = model.capacity_
    st = capacity["settings"]
    text = (f"shape {st['shape_variance']:.1%}, texture {st['texture_variance']:.1%} and combined "
            f"{st['combined_variance']:.1%} of the variance, {st['n_pixels']} texture samples "
            f"({model.n_params} parameters)")
    if capacity["how"] != "validated":
        return f"AAM capacity {capacity['how']} ({capacity['note']}): {text}"
    rows = capacity["curve"]
    chosen, default = rows[curve_row(rows, st)], rows[curve_row(rows, DEFAULTS)]
    return (f"AAM capacity validated on {capacity['n_heldout']} of {capacity['n_train'] + capacity['n_heldout']} "
            f"annotated frames over {len(rows)} settings: {text}; "
            f"held-out point error {chosen['error_mean']:.2%} of the inter-ocular distance "
            f"(the defaults': {default['error_mean']:.2%}; the shape model's floor: {chosen['floor_mean']:.2%})")

"""The generators Table 1 compares, by name, and how they are fitted and sampled together.

Our behaviour model (:class:`replicate.behaviour.BehaviourModel`) is ``"ours"`` everywhere; the
baselines are :data:`BASELINES`. Each is fitted with ``fit(Y, fps)`` and sampled with
``sample(n_frames, rng) -> (Y, states)``; trajectories are ``(n_frames, d)`` arrays of
appearance parameters.
"""

from __future__ import annotations

import numpy as np

from .baselines import AR2, VAR, GaussianIID
from .behaviour import BehaviourModel
from .errors import InputError
from .video_textures import VideoTextures

__all__ = ["BASELINES", "MODELS", "TITLES", "Fits", "min_frames", "require_frames", "fit_baselines", "fit_models",
           "generate", "generate_with_pose"]

#: The generators our model is compared with, by name, in the order of the table's columns: each
#: a class with ``fit(Y, fps, lengths=None)``, ``is_stable()`` and ``sample(n_frames, rng) ->
#: (Y, states)``. The AR(2) is the paper's baseline; VAR(p) the best linear model an information
#: criterion finds; video textures (:mod:`replicate.video_textures`) jump between similar frames
#: of the recording; the i.i.d. Gaussian is the floor.
BASELINES = {"ar2": AR2, "var": VAR, "textures": VideoTextures, "iid": GaussianIID}
#: The generators compared, in the order of the table's columns: ours, ours without its residual
#: (the same model sampled with ``junction="none"``), and the baselines.
MODELS = ("ours", "ours_no_residuals", *BASELINES)
#: Every generator's title in tables and legends.
TITLES = {"ours": "ours", "ours_no_residuals": "ours, no residuals", "ar2": "AR(2)", "var": "VAR(p)",
          "textures": "video textures", "iid": "i.i.d. Gaussian (floor)"}


class Fits(dict):
    """The fitted generators by name (:func:`fit_models`), with ``left_out``: ``{name: why}`` for
    each baseline that is not among them (unstable, or not fittable to these data)."""

    def __init__(self, models: dict, left_out: dict | None = None):
        super().__init__(models)
        self.left_out = dict(left_out or {})


def min_frames(n_groups: int | None = None, d: int = 0) -> int:
    """The fewest frames a trajectory of ``d`` parameters needs to be modelled with ``n_groups`` groups.

    ``3 n_groups + 1`` for the groups' sub-trajectories of at least 3 frames (with ``n_groups``
    None, chosen from the data: 2 groups of ``MEMBERS_PER_GROUP`` pieces), and ``2d + 3`` for
    the AR(2) fit; pass ``d = 0`` to check before tracking, when ``d`` is not known yet.
    """
    from .behaviour.model import MEMBERS_PER_GROUP

    pieces = 2 * MEMBERS_PER_GROUP if n_groups is None else n_groups
    return max(2 * d + 3, 3 * pieces + 1)


def require_frames(Y: np.ndarray, n_groups: int | None = None, what: str = "the trajectory") -> None:
    """Refuse a trajectory shorter than :func:`min_frames` asks, with an :class:`InputError` naming ``what``."""
    k, d = n_groups, Y.shape[1]
    needed = min_frames(k, d)
    if len(Y) < needed:
        raise InputError(f"{what} has {len(Y)} frames; modelling its {d} parameters needs at least {needed} "
                         f"({f'{k} groups, set by n_groups,' if k else 'groups'} of sub-trajectories of at least 3 frames, and "
                         f"2d + 3 = {2 * d + 3} for the AR(2) fit): use a longer video or fewer groups")


def fit_baselines(Y: np.ndarray, fps: float, lengths=None, require_stable_ar2: bool = True,
                  names=tuple(BASELINES)) -> Fits:
    """The baselines of :data:`BASELINES` named by ``names`` (default: all) fitted to ``Y``, ``(n_frames, d)``.

    A baseline that cannot be fitted to ``Y`` (VAR with one parameter) or whose fit is unstable
    (its simulation would diverge) is left out, and ``left_out`` says why; only the paper's
    AR(2) is required, with ``require_stable_ar2`` (with False, it is left out instead). None
    depends on our model's settings, so a sweep fits them once per trajectory.
    """
    Y = np.asarray(Y, float)
    baselines, left_out = {}, {}
    for name in names:
        cls = BASELINES[name]
        try:
            g = cls().fit(Y, fps, lengths)
        except InputError as err:
            if name == "ar2":
                raise
            left_out[name] = f"cannot be fitted: {err}"
            continue
        if g.is_stable():
            baselines[name] = g
        elif name == "ar2" and require_stable_ar2:
            raise InputError(f"the fit {g!r} is unstable: its simulation would diverge; "
                             "use a longer or smoother trajectory")
        else:
            left_out[name] = f"its fit {g!r} is unstable: its simulation would diverge"
    return Fits(baselines, left_out)


def fit_models(Y: np.ndarray, fps: float, require_stable_ar2: bool = True, segmentation=None, lengths=None,
               baselines: Fits | None = None, **behaviour_params) -> Fits:
    """Our behaviour model and every baseline of :data:`BASELINES` (:func:`fit_baselines`), fitted to ``Y``.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
    fps : float
    require_stable_ar2 : bool
        Refuse a trajectory whose AR(2) fit is unstable; with False, it is left out instead.
    segmentation : Segmentation, optional
        Passed to :meth:`BehaviourModel.fit` (nodes found before on the same frames).
    lengths : (n_sequences,) int ndarray, optional
        ``Y`` as several sequences concatenated (hmmlearn's convention): no model learns the
        step from one sequence's end to the next one's start.
    baselines : Fits, optional
        :func:`fit_baselines` of the same ``Y`` and ``lengths``, fitted before (a sweep's
        settings share them); default: fitted here.
    **behaviour_params
        Passed to :class:`BehaviourModel` (``n_groups``, ``n_neighbours``, ``every``, ...).

    Returns
    -------
    Fits
        ``{"ours": BehaviourModel, "ar2": AR2, ...}``, by the names of :data:`MODELS`.
    """
    Y = np.asarray(Y, float)
    require_frames(Y, behaviour_params.get("n_groups"))
    if baselines is None:
        baselines = fit_baselines(Y, fps, lengths, require_stable_ar2)
    ours = BehaviourModel(**behaviour_params).fit(Y, fps, lengths, segmentation=segmentation)
    return Fits({"ours": ours, **baselines}, baselines.left_out)


def generate(models: dict, n_frames: int, seed: int, junction: str = "smooth") -> dict:
    """One trajectory of ``n_frames`` from every generator, all from one seed.

    The AR process starts from the first two training points, as in the paper.

    Returns
    -------
    dict
        ``{name: (n_frames, d) ndarray}`` for :data:`MODELS` (a baseline only if fitted); ``"labels"``, the group of every
        frame of ours, and ``"starts"``, the first frame of each of its pieces (the same for
        ours without residuals: the same seed draws the same labels and pieces).
    """
    ours: BehaviourModel = models["ours"]
    if junction == "condition":         # its pieces are drawn given the previous end, so drawn apart
        joined, labels, starts = ours.sample_pieces(n_frames, rng=seed, junction=junction)
        plain, _, _ = ours.sample_pieces(n_frames, rng=seed, junction="none")
    else:
        both = ours.sample_junctions(n_frames, rng=seed, junctions=(junction, "none"))
        (joined, labels, starts), (plain, _, _) = both[junction], both["none"]
    out = {"ours": joined, "ours_no_residuals": plain, "labels": labels, "starts": starts}
    return {**out, **{name: models[name].sample(n_frames, rng=seed)[0] for name in BASELINES if name in models}}


def generate_with_pose(Y: np.ndarray, T: np.ndarray, fps: float, n_frames: int, seed: int,
                       junction: str = "smooth", segmentation=None, models: dict | None = None,
                       **behaviour_params) -> dict:
    """Generate the head's motion with its appearance: every generator fitted to ``Y`` with the
    pose as four more dimensions (:class:`replicate.scene.PoseCoordinates`).

    For rendering only: Table 1's scores stay on the appearance parameters, as in the paper.

    Parameters
    ----------
    Y : (n, d) ndarray
    T : (n, 2, 3) ndarray
        The tracked similarities of the same frames.
    fps : float
    n_frames, seed, junction :
        As in :func:`generate`.
    segmentation : Segmentation, optional
        The appearance model's nodes (its ``segmentation_``): the pieces of appearance and pose
        are then cut where those of the appearance are, and mean shift is not run again (a
        quarter of the fit's time on the 20000-frame dialog). By default the nodes are found on
        the appearance and pose together.
    models : dict, optional
        The generators fitted to ``Y`` alone (:func:`fit_models`). Those that copy the
        recording's frames (``copies_frames``: video textures) walk as they do there, ``seed``'s
        walk of :func:`generate`, each frame with the pose it was recorded with, and are not
        fitted again (the pose is part of the frame they copy; their fit was half the time of
        the dialog's refit).
    **behaviour_params
        As in :func:`fit_models`.

    Returns
    -------
    dict
        ``{name: (c, poses)}`` for each generator of :data:`MODELS` fitted: ``(n_frames, d)``
        appearance parameters and ``(n_frames, 2, 3)`` similarities.
    """
    from .scene import PoseCoordinates

    copying = {name: g for name, g in (models or {}).items() if getattr(g, "copies_frames", False)}
    pose = PoseCoordinates().fit(T, Y)
    YP = np.c_[Y, pose.transform(T)]
    baselines = fit_baselines(YP, fps, require_stable_ar2=False, names=[n for n in BASELINES if n not in copying])
    fitted = fit_models(YP, fps, segmentation=segmentation, baselines=baselines, **behaviour_params)
    gen = generate(fitted, n_frames, seed, junction=junction)
    d = Y.shape[1]
    out = {m: (gen[m][:, :d], pose.inverse_transform(gen[m][:, d:])) for m in MODELS if m in gen}
    for name, g in copying.items():
        c, frames = g.sample(n_frames, rng=seed)
        out[name] = (c, np.asarray(T)[frames])
    return {m: out[m] for m in MODELS if m in out}

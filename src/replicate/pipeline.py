"""The whole replication for one video: track, model, generate, score, render.

video ──track──▶ Y ──fit──▶ our model, AR(2), i.i.d. Gaussian ──sample──▶ generated Y ──score──▶
Table 1 row; generated Y ──synthesise──▶ video. The notebooks and the ``replicate`` command both
call these functions. Trajectories are ``(n_frames, n_params)`` arrays of appearance parameters.

References
----------
Bettinger & Cootes, FG 2004, Figure 1, §3–§5; the book's method chapter (book/method.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .aam import AAMFitter, AAMTracker, TrackResult, build_from_annotations
from .baselines import AR2, GaussianIID
from .behaviour import BehaviourModel
from .errors import InputError
from .io import read_archive, read_model, save_model, write_text_atomic
from .video import VideoReader, VideoWriter

__all__ = ["BASELINES", "track_video", "track_from", "tracking_report", "save_trajectory", "load_trajectory",
           "load_tracked_fitter", "min_frames", "require_frames", "fit_models", "generate",
           "render_trajectory", "write_results",
           "MODELS"]

#: The generators our model is compared with, by name: each a class with ``fit(Y, fps)``,
#: ``is_stable()`` and ``sample(n_frames, rng) -> (Y, states)`` (:mod:`replicate.baselines`).
BASELINES = {"ar2": AR2, "iid": GaussianIID}
#: The generators compared, in the order of the table's columns: ours, ours without its residual
#: (the same model sampled with ``junction="none"``), and the baselines.
MODELS = ("ours", "ours_no_residuals", *BASELINES)
#: Share of frames needing a global search (or failing even after it) above which tracking is
#: reported as having lost the face. Tracking a face that stays in view needs far fewer: 0.2% of
#: the synthetic dialog's frames, 0–1.6% of the real clips'.
LOST_SHARE = 0.05
#: The archive kinds of the trajectories that `replicate track` and `replicate generate` write.
TRAJECTORY_KINDS = ("TrackedTrajectory", "GeneratedTrajectory")


def track_video(video, annotations, progress: bool = False, index_base: int = 0) -> tuple[AAMFitter, TrackResult, float]:
    """Build an AAM from a video's annotated frames and track every frame.

    Tracking starts at the first annotated frame (frame 0 in the paper) and runs to the end; if
    that is not frame 0, the frames before it are tracked backwards from it
    (:meth:`replicate.aam.AAMTracker.track_from`).

    Parameters
    ----------
    video : str or Path
    annotations : str or Path
        Folder of ``.pts`` files named by frame index.
    progress : bool
    index_base : int
        The number naming the first frame in the file names (0, or 1 for 1-based datasets).

    Returns
    -------
    fitter : AAMFitter
    result : TrackResult
        ``result.c`` is the trajectory ``Y``, one row per frame of the video.
    fps : float
    """
    fitter, frames, shapes = build_from_annotations(video, annotations, index_base=index_base, progress=progress)
    result, fps = track_from(fitter, video, int(frames[0]), shapes[0], progress=progress)
    return fitter, result, fps


def track_from(fitter: AAMFitter, video, start: int, first_shape: np.ndarray,
               progress: bool = False) -> tuple[TrackResult, float]:
    """Track every frame of a video with a trained fitter (:meth:`AAMTracker.track_from`): from
    frame ``start``, whose landmarks are ``first_shape``, to the end, and the frames before it
    backwards from it.

    Returns
    -------
    result : TrackResult
        One row per frame of the video.
    fps : float

    Raises
    ------
    InputError
        If far fewer frames decode than the video's header announces.
    """
    reader = VideoReader(video)
    result = AAMTracker(fitter).track_from(reader, start, first_shape, progress=progress)
    # containers may overstate the count by a frame or two (variable frame rate); a truncated
    # file loses far more
    if len(result.c) < len(reader) - max(2, len(reader) // 100):
        raise InputError(f"{video}: truncated or corrupt: its header announces {len(reader)} frames but "
                         f"only {len(result.c)} decode; re-encode or re-download it")
    return result, reader.fps


def tracking_report(result: TrackResult) -> dict:
    """How often tracking lost the face, and where.

    Parameters
    ----------
    result : TrackResult

    Returns
    -------
    dict
        ``frames``; ``global_searches`` (frames whose first fit failed); ``lost`` (frames still
        above the failure threshold after the global search); ``troubled_share`` (frames with
        either); ``troubled_ranges``: ``[first, last]`` frame ranges of those frames; and
        ``warning``: a sentence when the share exceeds :data:`LOST_SHARE`, else None.
    """
    bad = np.asarray(result.global_search, bool) | np.asarray(result.lost, bool)
    edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(np.int8), 0]))
    ranges = [[int(a), int(b) - 1] for a, b in zip(edges[::2], edges[1::2])]
    share = float(bad.mean()) if len(bad) else 0.0
    warning = None
    if share > LOST_SHARE:
        shown = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in ranges[:6]) + (", ..." if len(ranges) > 6 else "")
        warning = (f"tracking lost the face in {int(bad.sum())} of {len(bad)} frames ({share:.0%}; frames {shown}): "
                   "the trajectory there may not follow the face; check those frames, annotate some of "
                   "them, or trim the video")
    return {"frames": len(bad), "global_searches": int(np.sum(result.global_search)),
            "lost": int(np.sum(result.lost)), "troubled_share": share, "troubled_ranges": ranges,
            "warning": warning}


def save_trajectory(path, kind: str, Y: np.ndarray, fps: float, arrays: dict | None = None,
                    meta: dict | None = None) -> Path:
    """Save a trajectory, with whatever belongs to it, as one archive (:func:`replicate.io.save_model`).

    Parameters
    ----------
    path : str or Path
    kind : str
        One of :data:`TRAJECTORY_KINDS`.
    Y : (n_frames, d) ndarray
    fps : float
    arrays, meta : dict, optional
        More arrays and JSON settings to keep in the same file (the AAM, the labels, ...).
    """
    return save_model(path, kind, {"Y": np.asarray(Y, float), **(arrays or {})}, {"fps": float(fps), **(meta or {})})


#: The trajectories `replicate run` keeps in its ``trajectories.npz``: the training one and every generator's.
RUN_TRAJECTORIES = ("training",) + MODELS


def _run_trajectories(path) -> bool:
    """Whether ``path`` is the ``trajectories.npz`` of `replicate run` (a plain npz with its arrays)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    return {"training.npy", "fps.npy"} <= names and "__kind__.npy" not in names


def load_trajectory(path, name: str | None = None, default: str = "training") -> tuple[np.ndarray, float]:
    """``(Y, fps)`` of a trajectory archive written by :func:`save_trajectory`, or of one of the
    trajectories in the ``trajectories.npz`` that `replicate run` writes.

    Parameters
    ----------
    path : str or Path
    name : str, optional
        For a run's ``trajectories.npz``: which of :data:`RUN_TRAJECTORIES` (``default`` if None).
    default : str

    Raises
    ------
    InputError
        Naming the file, if it is not such an archive, ``name`` is not among its trajectories,
        ``Y`` is not a finite ``(n_frames, d)`` array, or ``fps`` is not a positive number.
    """
    if _run_trajectories(path):
        name = name or default
        if name not in RUN_TRAJECTORIES:
            raise InputError(f"{path}: a run's trajectories are {', '.join(RUN_TRAJECTORIES)}; {name!r} is not one")
        with np.load(path, allow_pickle=False) as z:
            Y, fps = z[name], z["fps"].item() if z["fps"].ndim == 0 else z["fps"].tolist()
    else:
        if name is not None:
            raise InputError(f"{path}: a trajectory archive holds one trajectory; ':{name}' names one in a "
                             "run's trajectories.npz")
        arrays, meta, _ = read_archive(path, TRAJECTORY_KINDS)
        Y, fps = arrays["Y"], meta["fps"]
    if Y.ndim != 2 or Y.shape[0] < 2 or Y.shape[1] < 1 or not np.issubdtype(Y.dtype, np.number) \
            or not np.isfinite(Y).all():
        raise InputError(f"{path}: damaged trajectory: Y of shape {Y.shape} and dtype {Y.dtype}; expected "
                         "a finite (n_frames >= 2, d >= 1) array")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not np.isfinite(fps) or fps <= 0:
        raise InputError(f"{path}: damaged trajectory: fps is {fps!r}, not a positive number")
    return Y.astype(float), float(fps)


def load_tracked_fitter(path) -> AAMFitter:
    """The AAM that `replicate track` stored inside its trajectory archive (arrays prefixed ``aam.``)."""
    return read_model(path, "TrackedTrajectory", lambda arrays, meta: AAMFitter.from_arrays(
        {k[4:]: v for k, v in arrays.items() if k.startswith("aam.")}, meta["aam"]))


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


def fit_models(Y: np.ndarray, fps: float, require_stable_ar2: bool = True, segmentation=None,
               **behaviour_params) -> dict:
    """Our behaviour model and every baseline of :data:`BASELINES`, fitted to ``Y``.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
    fps : float
    require_stable_ar2 : bool
        Refuse a trajectory whose baseline fit is unstable (the AR(2)'s simulation would
        diverge); with False, such a fit is left out of the result instead.
    segmentation : Segmentation, optional
        Passed to :meth:`BehaviourModel.fit` (nodes found before on the same frames).
    **behaviour_params
        Passed to :class:`BehaviourModel` (``n_groups``, ``n_neighbours``, ``every``, ...).

    Returns
    -------
    dict
        ``{"behaviour": BehaviourModel, "ar2": AR2, "iid": GaussianIID}`` (without a baseline
        that is unstable and not required).
    """
    Y = np.asarray(Y, float)
    require_frames(Y, behaviour_params.get("n_groups"))
    baselines = {name: cls().fit(Y, fps) for name, cls in BASELINES.items()}
    unstable = [g for g in baselines.values() if not g.is_stable()]
    if unstable and require_stable_ar2:
        raise InputError(f"the fit {unstable[0]!r} is unstable: its simulation would diverge; "
                         "use a longer or smoother trajectory")
    models = {"behaviour": BehaviourModel(**behaviour_params).fit(Y, fps, segmentation=segmentation)}
    return {**models, **{name: g for name, g in baselines.items() if g.is_stable()}}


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
    behaviour: BehaviourModel = models["behaviour"]
    if junction == "condition":         # its pieces are drawn given the previous end, so drawn apart
        ours, labels, starts = behaviour.sample_pieces(n_frames, rng=seed, junction=junction)
        plain, _, _ = behaviour.sample_pieces(n_frames, rng=seed, junction="none")
    else:
        joined = behaviour.sample_junctions(n_frames, rng=seed, junctions=(junction, "none"))
        (ours, labels, starts), (plain, _, _) = joined[junction], joined["none"]
    out = {"ours": ours, "ours_no_residuals": plain, "labels": labels, "starts": starts}
    return {**out, **{name: models[name].sample(n_frames, rng=seed)[0] for name in BASELINES if name in models}}


def render_trajectory(fitter: AAMFitter, Y: np.ndarray, T: np.ndarray, size: tuple[int, int], path,
                      fps: float, gain: float = 40.0, offset: float = 128.0, background: np.ndarray | None = None,
                      progress: bool = False) -> Path:
    """Render a trajectory of appearance parameters as an H.264 video through the AAM.

    Parameters
    ----------
    fitter : AAMFitter
        Its model draws the faces.
    Y : (n_frames, n_params) ndarray
    T : (2, 3) or (n_frames, 2, 3) ndarray
        One similarity placing every face (the mean pose of the tracked video: the paper's
        rendering, where the behaviour lives in ``c``), or one per frame (a generated head
        motion, :func:`generate_with_pose`).
    size : (int, int)
        Frame ``(width, height)``.
    path : str or Path
        Output ``.mp4``, written atomically.
    fps : float
    gain, offset : float
        Grey levels of the model's normalised texture (the tracked frames' typical ones).
    background : (height, width, 3) uint8 ndarray, optional
        The video's scene without the face (:func:`replicate.scene.background_plate`): the face
        is then drawn in colour over it (:meth:`replicate.aam.AAM.synthesise_colour`). Without
        it, a grey face on a flat grey, as in the paper's figures.
    progress : bool

    Returns
    -------
    Path
    """
    import cv2
    from tqdm import tqdm

    model = fitter.model
    path = Path(path)
    T = np.asarray(T, float)
    poses = np.broadcast_to(T, (len(Y), 2, 3)) if T.ndim == 2 else T
    if len(poses) != len(Y):
        raise InputError(f"T has {len(poses)} poses for {len(Y)} frames of Y; pass one pose, or one per frame")
    if background is not None and background.shape[:2] != (size[1], size[0]):
        raise InputError(f"background of size {background.shape[1]}x{background.shape[0]} for "
                         f"{size[0]}x{size[1]} frames; build it from the same video")
    with VideoWriter(path, fps, size) as out, tqdm(Y, desc=f"rendering {path.name}", unit="frame",
                                                   disable=not progress) as bar:
        for c, pose in zip(bar, poses):
            if background is None:
                grey = model.synthesise(c, pose, size, background=float(offset), gain=gain, offset=offset)
                out.write(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR))
            else:
                out.write(model.synthesise_colour(c, pose, background, gain=gain, offset=offset))
    return path


def scene_of(reader: VideoReader, tracked: TrackResult) -> dict:
    """What rendering in the video's own scene needs: the ``background`` plate (from
    :data:`replicate.scene.PLATE_FRAMES` frames spread over the video, with the tracked face
    filled in), and the tracked frames' median texture ``gain`` and ``offset``."""
    from .scene import PLATE_FRAMES, background_plate

    n = len(tracked.c)
    idx = np.unique(np.linspace(0, n - 1, min(PLATE_FRAMES, n)).round().astype(int))
    frames = reader.read(idx)
    frames = [f if f.ndim == 3 else np.repeat(f[..., None], 3, axis=-1) for f in frames]
    return {"background": background_plate(frames, tracked.shapes[idx]),
            "gain": float(np.median(tracked.gain)), "offset": float(np.median(tracked.offset))}


#: The generators whose trajectories are rendered as videos.
RENDERED = ("ours", "ours_no_residuals", "ar2")


def render_in_scene(fitter: AAMFitter, reader: VideoReader, tracked: TrackResult, trajectories: dict,
                    out_dir, fps: float, prefix: str = "", progress: bool = False) -> dict:
    """Render trajectories in colour in the video's own scene (:func:`scene_of`).

    ``trajectories`` maps a name to ``(c, poses)``: ``(n, d)`` parameters and ``(n, 2, 3)``
    similarities (from :func:`generate_with_pose`), or ``(c, None)`` for the tracked mean pose.
    Writes ``out_dir / f"{prefix}{name}.mp4"`` for each (an odd frame side loses its last
    pixel row or column); returns ``{name: path}``."""
    scene = scene_of(reader, tracked)
    mean_pose = tracked.T.mean(axis=0)
    w, h = reader.size
    size = (w - w % 2, h - h % 2)             # H.264's 4:2:0 chroma needs even sides
    plate = np.ascontiguousarray(scene["background"][:size[1], :size[0]])
    return {name: render_trajectory(fitter, c, mean_pose if poses is None else poses, size,
                                    Path(out_dir) / f"{prefix}{name}.mp4", fps, gain=scene["gain"],
                                    offset=scene["offset"], background=plate, progress=progress)
            for name, (c, poses) in trajectories.items()}


def generate_with_pose(Y: np.ndarray, T: np.ndarray, fps: float, n_frames: int, seed: int,
                       junction: str = "smooth", segmentation=None, **behaviour_params) -> dict:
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
        are then cut where those of the appearance are, and mean shift is not run again (on the
        20000-frame dialog this fit took 2.6 s of CPU instead of 11.3). By default the nodes are
        found on the appearance and pose together.
    **behaviour_params
        As in :func:`fit_models`.

    Returns
    -------
    dict
        ``{name: (c, poses)}`` for each generator of :data:`MODELS` fitted: ``(n_frames, d)``
        appearance parameters and ``(n_frames, 2, 3)`` similarities.
    """
    from .scene import PoseCoordinates

    pose = PoseCoordinates().fit(T, Y)
    YP = np.c_[Y, pose.transform(T)]
    models = fit_models(YP, fps, require_stable_ar2=False, segmentation=segmentation, **behaviour_params)
    gen = generate(models, n_frames, seed, junction=junction)
    d = Y.shape[1]
    return {m: (gen[m][:, :d], pose.inverse_transform(gen[m][:, d:])) for m in MODELS if m in gen}


class _Encoder(json.JSONEncoder):
    def default(self, o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        return super().default(o)


def write_results(path, results: dict, *, indent: int | None = 1) -> None:
    """Write a results dict as JSON atomically (numpy values converted); ``indent=None`` writes
    it on one line, through the json module's C encoder (several times faster for large dicts)."""
    write_text_atomic(path, json.dumps(results, indent=indent, cls=_Encoder))


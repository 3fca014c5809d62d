"""One video, the whole replication: track, evaluate, render, save.

:func:`run_video` owns a per-video run; `replicate run`, `replicate report` and the book's
per-video page all go through it or through the stages it is made of, each a method of
:class:`VideoRun`:

1. :meth:`VideoRun.track`: the AAM from the annotations, every frame tracked, and the second take
   (where there is one) tracked with the same AAM the same way (:mod:`replicate.tracking`);
2. :meth:`VideoRun.evaluate`: every generator fitted, generated over seeds and scored
   (:func:`replicate.evaluation.evaluate`);
3. :meth:`VideoRun.render`: the first seconds of the generated trajectories drawn in the video's
   own scene (:func:`replicate.rendering.render_in_scene`);
4. :meth:`VideoRun.save`: one folder layout, :data:`RUN_FILES`.

A saved run is read back with :func:`load_run`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import tracking
from .archives import load_trajectory, save_run_trajectories
from .errors import InputError
from .results import Evaluation

__all__ = ["VideoRun", "SavedRun", "run_video", "load_run", "RUN_FILES"]

#: What a saved run's folder holds: the results (:class:`~replicate.results.Evaluation`), the
#: trajectories (:func:`replicate.archives.save_run_trajectories`), the AAM, our model and the
#: AR(2) baseline (each a model archive), and the rendered videos ``generated-NAME.mp4``.
RUN_FILES = ("results.json", "trajectories.npz", "aam.npz", "ours.npz", "ar2.npz")


@dataclass
class VideoRun:
    """One video's run, stage by stage.

    Attributes
    ----------
    video : Path
    name, label : str
        Short names: the run's, and its row label in a table.
    tracked : replicate.tracking.Tracked
        The AAM and the tracked trajectory (``tracked.result.c`` is ``Y``).
    reference : (n_reference, d) ndarray or None
        The second take, tracked with the same AAM.
    evaluation : Evaluation or None
        After :meth:`evaluate`.
    models : dict or None
        Every generator fitted to ``Y`` (:func:`replicate.generators.fit_models`), after :meth:`evaluate`.
    generated : dict or None
        The first seed's trajectories (:func:`replicate.generators.generate`), after :meth:`evaluate`.
    videos : dict
        ``{generator: Path}`` of the rendered videos, after :meth:`render`.
    settings : dict
        What :meth:`evaluate` was given.
    timings : dict
        Seconds of each stage.
    """

    video: Path
    name: str
    label: str
    tracked: tracking.Tracked
    reference: np.ndarray | None = None
    evaluation: Evaluation | None = None
    models: dict | None = None
    generated: dict | None = None
    videos: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def Y(self) -> np.ndarray:
        """The tracked trajectory, ``(n_frames, n_params)``."""
        return self.tracked.result.c

    @property
    def fps(self) -> float:
        return self.tracked.fps

    @property
    def fitter(self):
        return self.tracked.fitter

    @classmethod
    def track(cls, video, annotations, *, reference: tuple | None = None, index_base: int = 0,
              cache_dir=None, name: str | None = None, label: str | None = None,
              progress: bool = False) -> "VideoRun":
        """Stage 1: track the video, and its second take.

        Parameters
        ----------
        video : str or Path
        annotations : str or Path
            Folder of ``.pts`` files named by frame index.
        reference : (video, annotations), optional
            A second take of the same behaviour: the held-out data, tracked with this video's AAM.
        index_base : int
            The number naming the first frame in the file names (0, or 1 for 1-based datasets).
        cache_dir : str or Path, optional
            Keep the AAMs and trajectories there for later runs (:mod:`replicate.tracking`).
        name, label : str, optional
            Default: the video's file name without its suffix.
        progress : bool
        """
        t = time.perf_counter()
        tracked = tracking.track_video(video, annotations, index_base=index_base, cache_dir=cache_dir,
                                       progress=progress)
        timings = {"track": time.perf_counter() - t}
        take2 = None
        if reference is not None:
            t = time.perf_counter()
            take2 = tracking.track_take(tracked, *reference, index_base=index_base, cache_dir=cache_dir,
                                        progress=progress).c
            timings["track_take2"] = time.perf_counter() - t
        name = name or Path(video).stem
        return cls(Path(video), name, label or name, tracked, take2, timings=timings)

    def evaluate(self, **settings) -> Evaluation:
        """Stage 2: :func:`replicate.evaluation.evaluate` on the trajectory, held out on the
        second take (or the last 40% without one); ``settings`` are its keywords (``n_seeds``,
        ``seed``, ``pairs``, ``junction``, ``n_groups``, ...)."""
        from .evaluation import evaluate

        self.settings = dict(settings)
        evaluation, self.models, self.generated = evaluate(self.Y, self.fps, reference=self.reference, **settings)
        self.timings.update(evaluation.timings)
        self.evaluation = evaluation.with_run(**self._run_keys())
        return self.evaluation

    def _run_keys(self) -> dict:
        return {"video": str(self.video), "name": self.name, "label": self.label,
                "tracking": self.tracked.report(), "timings": self.timings}

    def render(self, folder, seconds: float = 60.0, pose: bool = True, progress: bool = False) -> dict:
        """Stage 3: render the first ``seconds`` of every generator of
        :data:`replicate.rendering.RENDERED` as ``folder/generated-NAME.mp4``, in the video's own scene.

        With ``pose``, each generator is refitted with the head's pose as four more dimensions,
        cut at the appearance's nodes (:func:`replicate.generators.generate_with_pose`), so the
        head moves (the video textures, which copy recorded frames, copy their poses too); the
        scores stay those of the appearance alone.
        """
        from .generators import generate_with_pose
        from .rendering import RENDERED, render_in_scene
        from .video import VideoReader

        if self.evaluation is None:
            raise RuntimeError("evaluate the run before rendering it")
        t = time.perf_counter()
        settings = self.evaluation.params
        n = min(len(self.Y), max(1, round(seconds * self.fps)))
        if pose:
            ours = self.models["ours"]    # its nodes and its band: the pose adds dimensions, no choices
            moving = generate_with_pose(self.Y, self.tracked.result.T, self.fps, n, settings["seed"],
                                        junction=settings["junction"], segmentation=ours.segmentation_,
                                        models=self.models, n_groups=self.settings.get("n_groups"),
                                        group_band=ours.group_band_)
            shown = {m: moving[m] for m in RENDERED if m in moving}
        else:
            shown = {m: (self.generated[m][:n], None) for m in RENDERED if m in self.generated}
        Path(folder).mkdir(parents=True, exist_ok=True)
        self.videos = render_in_scene(self.fitter, VideoReader(self.video), self.tracked.result, shown, folder,
                                      self.fps, prefix="generated-", progress=progress)
        self.timings["render"] = time.perf_counter() - t
        self.evaluation = self.evaluation.with_run(timings=self.timings)
        return self.videos

    def save(self, folder) -> Path:
        """Stage 4: write :data:`RUN_FILES` into ``folder`` (each atomically); return it."""
        if self.evaluation is None:
            raise RuntimeError("evaluate the run before saving it")
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        self.evaluation.with_run(timings=self.timings).to_json(folder / "results.json")
        save_run_trajectories(folder / "trajectories.npz", self.Y, self.fps, self.generated, self.reference)
        self.fitter.save(folder / "aam")
        self.models["ours"].save(folder / "ours")
        self.models["ar2"].save(folder / "ar2")
        return folder


def run_video(video, annotations, *, reference: tuple | None = None, index_base: int = 0, n_seeds: int | None = None,
              seed: int = 0, pairs: str = "upper", junction: str = "smooth", render_seconds: float | None = 60.0,
              render_pose: bool = True, out=None, cache_dir=None, name: str | None = None, label: str | None = None,
              progress: bool = False, **behaviour_params) -> VideoRun:
    """Track, evaluate, render and save one video: :meth:`VideoRun.track`, :meth:`VideoRun.evaluate`,
    :meth:`VideoRun.render` and :meth:`VideoRun.save`.

    Parameters
    ----------
    video, annotations, reference, index_base, cache_dir, name, label, progress :
        As in :meth:`VideoRun.track` (without ``reference``, the last 40% of the video is held out).
    n_seeds, seed, pairs, junction :
        As in :func:`replicate.evaluation.evaluate`.
    render_seconds : float or None
        Length of the rendered videos; None renders none.
    render_pose : bool
        Generate the head's motion with its appearance for the videos.
    out : str or Path, optional
        The folder to save the run into (:data:`RUN_FILES` and the videos); None saves nothing
        (and renders nothing).
    **behaviour_params
        Passed to :class:`replicate.behaviour.BehaviourModel` (``n_groups``, ``n_neighbours``, ``every``).

    Returns
    -------
    VideoRun
    """
    run = VideoRun.track(video, annotations, reference=reference, index_base=index_base, cache_dir=cache_dir,
                         name=name, label=label, progress=progress)
    run.evaluate(n_seeds=n_seeds, seed=seed, pairs=pairs, junction=junction, **behaviour_params)
    if out is not None:
        if render_seconds is not None:
            run.render(out, render_seconds, pose=render_pose, progress=progress)
        run.save(out)
    return run


@dataclass
class SavedRun:
    """A run read back from its folder (:func:`load_run`).

    Attributes
    ----------
    folder : Path
    evaluation : Evaluation
    fps : float
    trajectories : dict
        ``{name: (n_frames, d) ndarray}`` of every trajectory its ``trajectories.npz`` holds
        (:data:`replicate.archives.RUN_TRAJECTORIES`).
    """

    folder: Path
    evaluation: Evaluation
    fps: float
    trajectories: dict

    def evaluate(self, **settings) -> Evaluation:
        """The same trajectory evaluated again with other ``settings`` (keywords of
        :func:`replicate.evaluation.evaluate`), held out on the same data, with the run's seeds,
        pairs and junction unless they are given."""
        from .evaluation import evaluate

        p = self.evaluation.params
        settings = {"n_seeds": p["n_seeds"], "seed": p["seed"], "pairs": p["pairs"], "junction": p["junction"],
                    **settings}
        return evaluate(self.trajectories["training"], self.fps, reference=self.trajectories.get("reference"),
                        **settings)[0]


def load_run(folder) -> SavedRun:
    """Read a run that :meth:`VideoRun.save` wrote; :class:`InputError` naming what is missing."""
    from .archives import RUN_TRAJECTORIES

    folder = Path(folder)
    if not (folder / "results.json").is_file():
        raise InputError(f"{folder}: not a run's folder: no results.json")
    evaluation = Evaluation.from_json(folder / "results.json")
    path = folder / "trajectories.npz"
    with np.load(path, allow_pickle=False) as z:
        names = [n for n in RUN_TRAJECTORIES if n in z.files]
    trajectories = {n: load_trajectory(path, n)[0] for n in names}
    return SavedRun(folder, evaluation, load_trajectory(path)[1], trajectories)

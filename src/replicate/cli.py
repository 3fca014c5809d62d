"""The ``replicate`` command: the whole replication, or its pieces, on your own video.

    replicate run VIDEO (--annotations DIR | --auto-annotate N) --out DIR
    replicate report VIDEO (--annotations DIR | --auto-annotate N) --out DIR
    replicate annotate VIDEO --out DIR [--count N]
    replicate track VIDEO --annotations DIR --out TRAJECTORY.npz
    replicate fit TRAJECTORY.npz --out MODEL.npz
    replicate generate MODEL.npz --frames N --out GENERATED.npz
    replicate compare REFERENCE.npz GENERATED.npz    (or a run's trajectories.npz[:NAME])
    replicate sweep SWEEP.toml [--out DIR] [--scheduler ADDRESS | --workers N] [--auto-annotate N]

Outputs never touch what they should not: ``--out`` is refused when it is empty, the current
folder or a parent of it, an input or inside or around one, or an existing file or folder that
is not an earlier result of the same command. Every output is built under a temporary name and
swapped in whole at the end (:mod:`replicate.outputs`), so an interrupted or failed run
(SIGINT, SIGTERM or SIGHUP; exit status 128 + the signal) leaves the earlier result as it was;
a signal that arrives during the swap lets it finish, and the command says so and ends with 0.
A bad input or setting ends with one line on standard error, naming the file or flag, and exit
status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import signal
import sys
import threading
import warnings
from pathlib import Path


def _stopped_starting(signum, frame):
    # nothing is written yet; the import under way would otherwise end in a traceback
    print(f"replicate: stopped by {signal.Signals(signum).name} while starting; nothing was written",
          file=sys.stderr)
    os._exit(128 + signum)


# the imports below take a few tenths of a second; main() installs the handlers of a running command
_STARTING = ({s: signal.signal(s, _stopped_starting) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
             if threading.current_thread() is threading.main_thread() else {})

import numpy as np  # noqa: E402

from .behaviour.model import JUNCTIONS  # noqa: E402
from .errors import InputError, one_line  # noqa: E402
from .outputs import Interrupted, output_folder, prepare_output, raise_on_signals  # noqa: E402


def _started(handlers: dict) -> None:
    for signum, handler in handlers.items():
        signal.signal(signum, signal.SIG_DFL if handler is None else handler)


_started(_STARTING)

__all__ = ["main"]

#: Library parameter names and the flags that set them, for messages.
_FLAGS = {"n_groups": "--groups", "n_neighbours": "--neighbours", "index_base": "--index-base"}


class CLIError(InputError):
    """A bad use of the command, reported in one line."""


def _log(args, text: str) -> None:
    if not args.quiet:
        print(f"replicate: {text}", file=sys.stderr)


def _warn(text: str | None) -> None:
    if text:
        print(f"replicate: warning: {text}", file=sys.stderr)


def _npz(path) -> Path:
    """``--out`` of an archive: ``.npz`` added to a name without a suffix, another suffix refused
    (writing ``mine.txt.npz`` beside a user's ``mine.txt`` would surprise)."""
    path = Path(path)
    if path.suffix == ".npz" or not str(path).strip():
        return path
    if path.suffix:
        raise CLIError(f"--out {path}: an archive's name ends in .npz; name it {path.with_suffix('.npz')} "
                       f"or {path.name}.npz")
    return path.with_name(path.name + ".npz")


def _existing(path) -> Path:
    """``path``, or ``path.npz`` where only that exists (the model arguments may omit it)."""
    path = Path(path)
    return path if path.exists() or not _npz(path).exists() else _npz(path)


def _inputs(args) -> list[Path]:
    return [Path(p) for p in (getattr(args, "video", None), getattr(args, "annotations", None),
                              getattr(args, "reference_video", None), getattr(args, "reference_annotations", None))
            if p]


def _reference(args) -> tuple | None:
    """The second take, ``(video, annotations)``, or None; both flags or neither."""
    if bool(args.reference_video) != bool(args.reference_annotations):
        raise CLIError("a second take needs both --reference-video and --reference-annotations")
    return (args.reference_video, args.reference_annotations) if args.reference_video else None


def _check_video(args) -> None:
    """Refuse, before any work, a video that does not open or is too short to track or model."""
    from .generators import min_frames
    from .video import VideoReader

    n = len(VideoReader(args.video))
    frames = f"{args.video}: {n} frame{'s' * (n != 1)}"
    if not hasattr(args, "groups"):                  # annotate, track
        if n < 2:
            raise CLIError(f"{frames}; tracking needs at least 2")
        return
    need = min_frames(args.groups)
    if n < need:
        why = (f"3 x --groups + 1, with --groups {args.groups}" if args.groups else
               "2 groups of sub-trajectories, about 5 each, of 3 frames or more")
        raise CLIError(f"{frames}; modelling a video needs at least {need} ({why}): use a longer video"
                       + (" or lower --groups" if args.groups else ""))


def _annotations(args, work: Path) -> Path:
    """The annotation folder: given, or made by dlib into the work folder."""
    if args.annotations:
        return Path(args.annotations)
    folder = work / "annotations"
    frames = _annotate(args.video, folder, args.auto_annotate, args.quiet)
    _log(args, f"dlib annotated {len(frames)} frames")
    return folder


def _annotate(video, folder: Path, count: int, quiet: bool) -> np.ndarray:
    from .annotate import annotate_video

    return annotate_video(video, folder, count=count, progress=not quiet)


def _tracked(args, tracked, warn: bool = True) -> dict:
    """Log what tracking made of the video and (with ``warn``) warn where it lost the face; its report."""
    from .aam.capacity import describe

    report = tracked.report()
    _log(args, describe(tracked.fitter.model))
    if warn:
        _warn(report["warning"])
    return report


# --- subcommands ------------------------------------------------------------------------------------

def cmd_run(args) -> None:
    from .baselines import estimator_note
    from .generators import MODELS
    from .run import VideoRun

    _check_video(args)
    reference = _reference(args)
    out = prepare_output(args.out, "run", _inputs(args))
    with output_folder(out, "run") as work:
        run = VideoRun.track(args.video, _annotations(args, work), reference=reference, index_base=args.index_base,
                             progress=not args.quiet)
        report = _tracked(args, run.tracked, warn=False)     # warned once the trajectory is modelled
        _log(args, f"tracked {len(run.Y)} frames ({report['global_searches']} global searches)")
        try:
            run.evaluate(n_seeds=args.seeds, seed=args.seed, junction=args.junction, n_groups=args.groups,
                         n_neighbours=args.neighbours)
        except InputError as err:
            if not report["warning"]:
                raise
            # the trajectory's fault lies in the frames where the face was lost, not in its columns
            raise CLIError(f"{args.video}: tracking lost the face in {report['troubled_share']:.0%} of the frames, "
                           f"and the trajectory cannot be modelled ({str(err).split('; ')[0]}); trim the video to the "
                           "frames where the face is seen, or annotate some of the lost ones") from None
        _warn(report["warning"])
        run.render(work, args.seconds, pose=args.pose, progress=not args.quiet)
        run.save(work)
    evaluation = run.evaluation
    for side, title in (("training", "against the training video"), ("heldout", "held out")):
        print(f"{title} ({evaluation.heldout['kind']})" if side == "heldout" else title)
        table = evaluation.table(side)
        fits = "training" if side == "training" or "split" not in evaluation.left_out else "split"
        left_out, ar2 = evaluation.left_out[fits], evaluation.baselines[fits].get("ar2")
        for m in (m for m in MODELS if m != "ours_no_residuals"):
            if m not in table:
                print(f"  {m:8s} -: left out, {left_out.get(m, 'not fitted')}")
                continue
            note = estimator_note(ar2) if m == "ar2" else ""
            print(f"  {m:8s} " + "   ".join(f"{kind} {s.mean:.3f} ± {s.se:.3f}" for kind, s in table[m].items())
                  + (f"   ({note})" if note else ""))
    print(f"results in {out}")


def cmd_report(args) -> None:
    import subprocess

    import papermill as pm

    template = Path(__file__).resolve().parent / "templates" / "behaviour_video.ipynb"
    if not template.is_file():
        raise CLIError(f"the report template {template} is missing: reinstall the package "
                       "(it ships as package data)")
    _check_video(args)
    reference = _reference(args) or ("", "")
    out = prepare_output(args.out, "report", _inputs(args))
    with output_folder(out, "report") as work:
        annotations = _annotations(args, work)
        work = work.resolve()               # the notebook runs in src/: relative paths would move
        src = work / "src"
        (src / "_static").mkdir(parents=True)
        name = Path(args.video).stem
        params = dict(video=str(Path(args.video).resolve()), annotations=str(Path(annotations).resolve()),
                      name=name, label=name, reference_video=str(Path(reference[0]).resolve()) if reference[0] else "",
                      reference_annotations=str(Path(reference[1]).resolve()) if reference[1] else "",
                      n_groups=args.groups, n_neighbours=args.neighbours, seed=args.seed, n_seeds=args.seeds,
                      junction=args.junction,
                      render_seconds=args.seconds, render_pose=args.pose,
                      index_base=args.index_base,
                      results_dir=str(work / "results"), static_dir=str(src / "_static"))
        _log(args, f"running {template.name} with papermill")
        try:
            # the kernel's own log (e.g. its note on unencrypted local TCP) is not the user's concern
            pm.execute_notebook(str(template), str(src / "report.ipynb"), parameters=params, cwd=str(src),
                                kernel_name="python3", progress_bar=not args.quiet,
                                extra_arguments=["--IPKernelApp.log_level=CRITICAL"])
        except pm.PapermillExecutionError as err:
            raise CLIError(f"the report notebook failed: {err.ename}: {err.evalue}") from None
        from .results import Evaluation

        _warn(Evaluation.from_json(work / "results" / name / "results.json").tracking["warning"])
        (src / "_config.yml").write_text(
            f'title: "Behaviour of {name}"\nexecute:\n  execute_notebooks: "off"\n'
            'sphinx:\n  config:\n    nb_render_markdown_format: myst\n'
            'exclude_patterns: ["_build", "results"]\n')
        (src / "_toc.yml").write_text("format: jb-book\nroot: report\n")
        # jupyter-book's command through this interpreter: found wherever the package is installed
        jb = [sys.executable, "-c", "from jupyter_book.cli.main import main; main()"]
        done = subprocess.run(jb + ["build", str(src), "--path-output", str(work), "--builder", "html", "--quiet"],
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise CLIError(f"jupyter-book could not build the report: {done.stderr.strip().splitlines()[-1:]}")
        shutil.move(str(work / "_build" / "html"), str(work / "html"))
        shutil.rmtree(work / "_build", ignore_errors=True)
    print(f"report: {out / 'html' / 'report.html'}")


def cmd_annotate(args) -> None:
    _check_video(args)
    out = prepare_output(args.out, "annotate", [args.video])
    frames = _annotate(args.video, out, args.count, args.quiet)
    print(f"annotated {len(frames)} frames into {out}")


def cmd_track(args) -> None:
    from .archives import save_trajectory
    from .tracking import track_video

    _check_video(args)
    out = prepare_output(_npz(args.out), "track", _inputs(args), kind="file", archive="TrackedTrajectory")
    run = track_video(args.video, args.annotations, index_base=args.index_base, progress=not args.quiet)
    report = _tracked(args, run)
    fitter, tracked, fps = run.fitter, run.result, run.fps
    aam_arrays, aam_meta = fitter.to_arrays()
    save_trajectory(
        out, "TrackedTrajectory", tracked.c, fps,
        arrays=dict(T=tracked.T, shapes=tracked.shapes, errors=tracked.errors, global_search=tracked.global_search,
                    lost=tracked.lost, **{f"aam.{k}": v for k, v in aam_arrays.items()}),
        meta={"video": str(args.video), "tracking": report, "aam": aam_meta})
    print(f"{len(tracked.c)} frames, {tracked.c.shape[1]} parameters, "
          f"{report['global_searches']} global searches: {out} (trajectory and AAM)")


def cmd_fit(args) -> None:
    from .behaviour import BehaviourModel
    from .archives import load_trajectory
    from .generators import require_frames

    trajectory = _existing(args.trajectory)
    Y, fps = load_trajectory(trajectory)
    require_frames(Y, args.groups, what=str(trajectory))
    out = prepare_output(_npz(args.out), "fit", [trajectory], kind="file", archive="BehaviourModel")
    try:
        model = BehaviourModel(n_groups=args.groups, n_neighbours=args.neighbours).fit(Y, fps)
    except InputError as err:               # about these frames: say which file they came from
        raise InputError(f"{trajectory}: {err}") from None
    model.save(out)
    print(f"{len(model.pieces_)} sub-trajectories in {model.n_groups_} groups: {out}")


def cmd_generate(args) -> None:
    from .behaviour import BehaviourModel
    from .archives import save_trajectory

    path = _existing(args.model)
    model = BehaviourModel.load(path)
    out = prepare_output(_npz(args.out), "generate", [path], kind="file", archive="GeneratedTrajectory")
    Y, labels, starts = model.sample_pieces(args.frames, rng=args.seed, junction=args.junction)
    save_trajectory(out, "GeneratedTrajectory", Y, model.fps_, arrays={"labels": labels, "starts": starts},
                    meta={"model": str(args.model), "seed": args.seed, "junction": args.junction})
    print(f"{args.frames} frames: {out}")


def _trajectory_arg(arg: str) -> tuple[str, str | None]:
    """``FILE`` or ``FILE:NAME`` (a trajectory of a run's ``trajectories.npz``) as ``(path, name)``."""
    from .archives import split_source

    path, name = split_source(arg)
    return (path, name) if name else (_existing(path), None)


def cmd_compare(args) -> None:
    from .archives import load_trajectory
    from .compare import compare

    ref, _ = load_trajectory(*_trajectory_arg(args.reference), default="training")
    gen, _ = load_trajectory(*_trajectory_arg(args.generated), default="ours")
    if ref.shape[1] != gen.shape[1]:
        raise CLIError(f"{args.reference} has {ref.shape[1]} parameters per frame but {args.generated} has "
                       f"{gen.shape[1]}: compare trajectories of the same model")
    for Y, given in ((ref, args.reference), (gen, args.generated)):
        if len(Y) < 3:
            raise CLIError(f"{given} has {len(Y)} frames; comparing speeds needs at least 3")
    result = compare(ref, gen, pairs=args.pairs)
    print(json.dumps({k: {"mu": v.mu, "sigma": v.sigma} for k, v in result.items()}) if args.json else
          "\n".join(f"{k:8s} {v}" for k, v in result.items()))


def cmd_sweep(args) -> None:
    from .sweep import run_sweep
    from .sweepfile import read_sweep

    try:
        sweep = read_sweep(args.sweep, out=args.out, auto_annotate=args.auto_annotate)
    except InputError as err:
        err.file_keys = True                # it names the file's keys, not this command's flags
        raise
    outcome = run_sweep(sweep, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet,
                        log=lambda text: _log(args, text))
    done = sum(outcome.computed.values())
    print(f"{len(outcome.table)} rows ({outcome.errors} with an error); {done} tasks computed, "
          f"{sum(outcome.reused.values())} reused: {outcome.out / 'table.csv'}, {outcome.out / 'summary.csv'}")


# --- parsing ------------------------------------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    """argparse, with its complaints in one line (``--help`` still prints the usage)."""

    def error(self, message):
        command = self.prog.removeprefix("replicate").strip()
        print(f"replicate: error: {command + ': ' if command else ''}{message}", file=sys.stderr)
        sys.exit(2)


def _at_least(low: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is below the minimum, {low}")
        return value
    parse.__name__ = "whole number"
    return parse


def _duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text} seconds: give a finite duration above 0")
    return value


def _joined_negative_words(argv: list[str]) -> list[str]:
    """``--flag -inf`` (or ``-nan``) as ``--flag=-inf``: argparse takes a word starting with "-"
    that is not a plain number for another flag, and would answer "expected one argument"."""
    out = []
    for word in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and re.fullmatch(r"-(inf|infinity|nan)", word, re.I):
            out[-1] = f"{out[-1]}={word}"
        else:
            out.append(word)
    return out


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="replicate", description="The whole replication of Bettinger & Cootes (FG 2004), or its pieces, on your own video.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name, func, help_):
        s = sub.add_parser(name, help=help_, description=help_)
        s.set_defaults(func=func)
        s.add_argument("--quiet", action="store_true", help="no progress bars or notes (warnings still show)")
        return s

    def index_base(s):
        s.add_argument("--index-base", type=int, default=0, choices=(0, 1),
                       help="the number naming the first frame in the .pts file names (0; 1 for 300-VW style)")

    def groups(s):
        s.add_argument("--groups", type=_at_least(1), default=None,
                       help="K, the number of sub-trajectory groups (default: from the data, about 5 "
                            "sub-trajectories a group, at most 12; the paper used 12)")
        s.add_argument("--neighbours", type=_at_least(2), default=None,
                       help="mean shift's neighbours n: fewer find more, smaller modes, so more and "
                            "shorter sub-trajectories (default: from the trajectory's length)")

    def junction(s):
        s.add_argument("--junction", choices=JUNCTIONS, default="smooth",
                       help="how generated pieces meet: smooth (the gap and the change of velocity "
                            "closed by a cubic Hermite blend over the first half of the piece), early (the "
                            "gap closed linearly over the first half), linear (the paper's residual model, over the whole piece), condition "
                            "(drawn given the previous end), none")

    def inputs(s):
        s.add_argument("video", help="the video file")
        g = s.add_mutually_exclusive_group(required=True)
        g.add_argument("--annotations", help="folder of .pts files named by frame index")
        g.add_argument("--auto-annotate", type=_at_least(2), metavar="N",
                       help="annotate N (>= 2) evenly spread frames with dlib instead (pip install -r requirements-dlib.txt)")
        s.add_argument("--out", required=True, help="output folder: new, empty, or an earlier result of this "
                                                    "command (replaced whole at the end)")
        s.add_argument("--reference-video", metavar="VIDEO",
                       help="a second take of the same behaviour, scored against as held-out data "
                            "(default: the last 40%% of VIDEO, every model refitted to the rest)")
        s.add_argument("--reference-annotations", metavar="DIR", help="the second take's .pts folder")
        index_base(s)
        groups(s)
        s.add_argument("--seed", type=_at_least(0), default=0, help="the first generation seed (>= 0; 0)")
        s.add_argument("--seeds", type=_at_least(1), default=None,
                       help="generated trajectories per model (default: 10-50, enough for 20000 generated frames)")
        junction(s)
        s.add_argument("--seconds", type=_duration, default=60.0, help="length of the rendered videos (60)")
        s.add_argument("--pose", action="store_true",
                       help="generate the head's motion with its appearance for the rendered videos "
                            "(the scores stay on the appearance parameters)")

    inputs(add("run", cmd_run, "track, fit our model and AR(2), generate, score, render"))
    inputs(add("report", cmd_report, "run the book's per-video notebook on VIDEO and build an HTML report"))
    s = add("annotate", cmd_annotate, "mark frames of VIDEO with dlib's 68-point landmarker")
    s.add_argument("video")
    s.add_argument("--out", required=True, help="folder of .pts files to create (new, empty, or an earlier "
                                                "result of `replicate annotate`)")
    s.add_argument("--count", type=_at_least(2), default=150, help="frames to annotate (>= 2; 150)")
    s = add("track", cmd_track, "build an AAM from the annotations and track every frame")
    s.add_argument("video")
    s.add_argument("--annotations", required=True, help="folder of .pts files named by frame index")
    s.add_argument("--out", required=True, help="trajectory archive to write (.npz; it holds the AAM too)")
    index_base(s)
    s = add("fit", cmd_fit, "fit our behaviour model to a trajectory")
    s.add_argument("trajectory", help="a .npz written by `replicate track`")
    s.add_argument("--out", required=True, help="model archive to write (.npz)")
    groups(s)
    s = add("generate", cmd_generate, "sample a trajectory from a fitted behaviour model")
    s.add_argument("model", help="the archive written by `replicate fit`")
    s.add_argument("--frames", type=_at_least(1), required=True, help="frames to generate (>= 1)")
    s.add_argument("--seed", type=_at_least(0), default=0, help="generation seed (>= 0; 0)")
    junction(s)
    s.add_argument("--out", required=True, help="trajectory archive to write (.npz)")
    s = add("compare", cmd_compare, "Bhattacharyya overlaps of position and speed histograms")
    s.add_argument("reference", help="trajectory archive of the reference (from track), or a run's "
                                     "trajectories.npz[:NAME] (default NAME: training)")
    s.add_argument("generated", help="trajectory archive of the generated behaviour (from generate), or a "
                                     "run's trajectories.npz[:NAME] (ours, ours_no_residuals, ar2, iid; default ours)")
    s.add_argument("--pairs", choices=("upper", "all"), default="upper")
    s.add_argument("--json", action="store_true", help="print JSON")
    s = add("sweep", cmd_sweep, "videos x settings x seeds on Dask distributed, resumable, into one table")
    s.add_argument("sweep", help="the sweep file (.toml, .yaml or .yml): videos, grid, seeds, out")
    s.add_argument("--out", help="output folder (default: the file's out): new, empty, or an earlier sweep's, "
                                 "whose finished tasks are reused")
    where = s.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="a running Dask scheduler (tcp://HOST:8786, e.g. from dask-jobqueue); "
                            "default: a local cluster")
    where.add_argument("--workers", type=_at_least(1), default=None,
                       help="worker processes of the local cluster (default: the machine's cores)")
    s.add_argument("--auto-annotate", type=_at_least(2), metavar="N",
                   help="dlib annotates N frames of the videos that give no annotations")
    return p


def _one_line(err: BaseException) -> str:
    """The message of a bad-input error, in one line, with library parameters named by their flags
    (except where it names the keys of a file)."""
    if getattr(err, "file_keys", False):
        return one_line(err)
    return re.sub(r"\b(" + "|".join(_FLAGS) + r")\b", lambda m: _FLAGS[m.group(1)], one_line(err))


def main(argv=None) -> int:
    # ffmpeg inside OpenCV would print its own complaint about a damaged file; ours is enough
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    raise_on_signals()
    try:
        args = _parser().parse_args(_joined_negative_words(sys.argv[1:] if argv is None else list(argv)))
        with warnings.catch_warnings():
            # numerical warnings on bad data are followed by our own error; they are noise here
            warnings.simplefilter("ignore", RuntimeWarning)
            args.func(args)
    except Interrupted as sig:
        # a signal landing while a progress bar draws its first line leaves that line open:
        # return to its start (and, on a terminal, clear it) so the message stands alone
        restart = "\r\x1b[K" if sys.stderr.isatty() else "\r"
        print(f"{restart}replicate: stopped by {sig}; no partial output was left", file=sys.stderr)
        return 128 + sig.signum
    except (InputError, OSError) as err:
        print(f"replicate: error: {_one_line(err)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

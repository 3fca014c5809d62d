"""The ``replicate`` command: the whole replication, or its pieces, on your own video.

    replicate run VIDEO (--annotations DIR | --auto-annotate N) --out DIR
    replicate report VIDEO (--annotations DIR | --auto-annotate N) --out DIR
    replicate annotate VIDEO --out DIR [--count N]
    replicate track VIDEO --annotations DIR --out TRAJECTORY.npz
    replicate fit TRAJECTORY.npz --out MODEL
    replicate generate MODEL --frames N --out GENERATED.npz
    replicate compare REFERENCE.npz GENERATED.npz

Every output is written under a temporary name and moved into place at the end, so an
interrupted or failed run leaves nothing half-written. A bad input ends with one line on
standard error and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .io import write_npz_atomic

__all__ = ["main"]


class CLIError(Exception):
    """A problem to report in one line."""


@contextmanager
def _output_folder(out: Path):
    """A temporary folder beside ``out`` that replaces it on success and vanishes on failure."""
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    except OSError as err:
        raise CLIError(f"cannot write the output folder {out}: {err.strerror or err}") from None
    try:
        yield tmp
        if out.exists():
            shutil.rmtree(out) if out.is_dir() else out.unlink()
        os.chmod(tmp, 0o755)
        os.replace(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _check_output_file(path: Path) -> Path:
    """``path`` if its folder exists and is writable, else a one-line error."""
    path = Path(path)
    if not path.parent.is_dir():
        raise CLIError(f"cannot write {path}: the folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK):
        raise CLIError(f"cannot write {path}: {path.parent} is not writable")
    return path


def _annotations(args, work: Path) -> Path:
    """The annotation folder: given, or made by dlib into the work folder."""
    if args.annotations:
        return Path(args.annotations)
    from .annotate import annotate_video

    folder = work / "annotations"
    frames = annotate_video(args.video, folder, count=args.auto_annotate, progress=not args.quiet)
    _log(args, f"dlib annotated {len(frames)} frames")
    return folder


def _log(args, text: str) -> None:
    if not args.quiet:
        print(f"replicate: {text}", file=sys.stderr)


def _load_trajectory(path) -> tuple[np.ndarray, float]:
    path = Path(path)
    if not path.is_file():
        raise CLIError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as z:
            return z["Y"], float(z["fps"])
    except (KeyError, ValueError, OSError) as err:
        raise CLIError(f"{path}: not a trajectory file written by `replicate track` ({err})") from None


# --- subcommands ------------------------------------------------------------------------------------

def cmd_run(args) -> None:
    from . import pipeline

    out = Path(args.out)
    with _output_folder(out) as work:
        t0 = time.perf_counter()
        annotations = _annotations(args, work)
        fitter, tracked, fps = pipeline.track_video(args.video, annotations, progress=not args.quiet,
                                                    index_base=args.index_base)
        Y = tracked.c
        _log(args, f"tracked {len(Y)} frames ({int(tracked.global_search.sum())} global searches)")
        models = pipeline.fit_models(Y, fps, n_groups=args.groups)
        gen = pipeline.generate(models, Y, len(Y), args.seed)
        scores = {m: pipeline.score(Y, gen[m]) for m in pipeline.MODELS}
        table = {m: {k: {"mu": s[k].mu, "sigma": s[k].sigma} for k in ("position", "speed")}
                 for m, s in scores.items()}
        for k in ("position", "speed"):
            table["ours"][k]["p_vs_ar2"] = pipeline.significance(scores["ours"][k], scores["ar2"][k])
        n_render = min(len(Y), int(args.seconds * fps))
        size = _video_size(args.video)
        for m in ("ours", "ours_no_residuals", "ar2"):
            pipeline.render_trajectory(fitter, gen[m][:n_render], tracked.T.mean(axis=0), size,
                                       work / f"generated-{m}.mp4", fps, progress=not args.quiet)
        write_npz_atomic(work / "trajectories.npz", dict(training=Y, fps=fps, **{m: gen[m] for m in pipeline.MODELS}))
        fitter.save(work / "aam")
        models["behaviour"].save(work / "behaviour")
        models["ar2"].save(work / "ar2")
        pipeline.write_results(work / "results.json", {
            "video": str(args.video), "frames": len(Y), "fps": fps, "d": Y.shape[1],
            "global_searches": int(tracked.global_search.sum()), "scores": table,
            "seconds": time.perf_counter() - t0})
    for m in ("ours", "ar2"):
        s = table[m]
        print(f"{m:5s} position {s['position']['mu']:.3f} ± {s['position']['sigma']:.3f}   "
              f"speed {s['speed']['mu']:.3f} ± {s['speed']['sigma']:.3f}")
    print(f"results in {out}")


def _video_size(video) -> tuple[int, int]:
    from .video import VideoReader

    w, h = VideoReader(video).size
    return w - w % 2, h - h % 2


def cmd_report(args) -> None:
    import papermill as pm

    root = Path(__file__).resolve().parents[2]
    template = root / "book" / "behaviour_video.ipynb"
    if not template.is_file():
        raise CLIError(f"the report template {template} is missing: `replicate report` runs from a "
                       "checkout of the project (use `replicate run` otherwise)")
    out = Path(args.out)
    with _output_folder(out) as work:
        annotations = _annotations(args, work)
        src = work / "src"
        (src / "_static").mkdir(parents=True)
        name = Path(args.video).stem
        params = dict(video=str(Path(args.video).resolve()), annotations=str(Path(annotations).resolve()),
                      name=name, label=name, reference_video="", reference_annotations="",
                      n_groups=args.groups, seed=args.seed, render_seconds=args.seconds,
                      index_base=args.index_base,
                      results_dir=str(work / "results"), static_dir=str(src / "_static"))
        _log(args, f"running {template.name} with papermill")
        try:
            pm.execute_notebook(str(template), str(src / "report.ipynb"), parameters=params, cwd=str(src),
                                kernel_name="python3", progress_bar=not args.quiet)
        except pm.PapermillExecutionError as err:
            raise CLIError(f"the report notebook failed: {err.ename}: {err.evalue}") from None
        (src / "_config.yml").write_text(
            f'title: "Behaviour of {name}"\nexecute:\n  execute_notebooks: "off"\n'
            'sphinx:\n  config:\n    nb_render_markdown_format: myst\n'
            'exclude_patterns: ["_build", "results"]\n')
        (src / "_toc.yml").write_text("format: jb-book\nroot: report\n")
        import subprocess

        exe = Path(sys.executable).parent / "jupyter-book"
        done = subprocess.run([str(exe) if exe.exists() else "jupyter-book", "build", str(src), "--path-output",
                               str(work), "--builder", "html", "--quiet"], capture_output=True, text=True)
        if done.returncode != 0:
            raise CLIError(f"jupyter-book could not build the report: {done.stderr.strip().splitlines()[-1:]}")
        shutil.move(str(work / "_build" / "html"), str(work / "html"))
        shutil.rmtree(work / "_build", ignore_errors=True)
    print(f"report: {out / 'html' / 'report.html'}")


def cmd_annotate(args) -> None:
    from .annotate import annotate_video

    frames = annotate_video(args.video, Path(args.out), count=args.count, progress=not args.quiet)
    print(f"annotated {len(frames)} frames into {args.out}")


def cmd_track(args) -> None:
    from . import pipeline

    out = _check_output_file(Path(args.out))
    fitter, tracked, fps = pipeline.track_video(args.video, args.annotations, progress=not args.quiet,
                                                index_base=args.index_base)
    write_npz_atomic(out, dict(Y=tracked.c, fps=fps, T=tracked.T, shapes=tracked.shapes, errors=tracked.errors,
              global_search=tracked.global_search))
    fitter.save(out.with_name(out.stem + "-aam"))
    print(f"{len(tracked.c)} frames, {tracked.c.shape[1]} parameters, "
          f"{int(tracked.global_search.sum())} global searches: {out}")


def cmd_fit(args) -> None:
    from .behaviour import BehaviourModel

    Y, fps = _load_trajectory(args.trajectory)
    out = _check_output_file(Path(args.out))
    model = BehaviourModel(n_groups=args.groups).fit(Y, fps)
    model.save(out)
    print(f"{len(model.pieces_)} sub-trajectories in {args.groups} groups: {out}.npz, {out}.json")


def cmd_generate(args) -> None:
    from .behaviour import BehaviourModel

    try:
        model = BehaviourModel.load(args.model)
    except (FileNotFoundError, ValueError) as err:
        raise CLIError(str(err)) from None
    out = _check_output_file(Path(args.out))
    Y, labels = model.sample(args.frames, rng=args.seed, residuals=not args.no_residuals)
    write_npz_atomic(out, dict(Y=Y, labels=labels, fps=model.fps_))
    print(f"{args.frames} frames: {out}")


def cmd_compare(args) -> None:
    from .compare import compare

    ref, _ = _load_trajectory(args.reference)
    gen, _ = _load_trajectory(args.generated)
    result = compare(ref, gen, pairs=args.pairs)
    print(json.dumps({k: {"mu": v.mu, "sigma": v.sigma} for k, v in result.items()}) if args.json else
          "\n".join(f"{k:8s} {v}" for k, v in result.items()))


# --- parsing ------------------------------------------------------------------------------------------

def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="replicate", description="The whole replication of Bettinger & Cootes (FG 2004), or its pieces, on your own video.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name, func, help_):
        s = sub.add_parser(name, help=help_, description=help_)
        s.set_defaults(func=func)
        s.add_argument("--quiet", action="store_true", help="no progress bars or notes")
        return s

    def inputs(s):
        s.add_argument("video", help="the video file")
        g = s.add_mutually_exclusive_group(required=True)
        g.add_argument("--annotations", help="folder of .pts files named by frame index")
        g.add_argument("--auto-annotate", type=int, metavar="N",
                       help="annotate N evenly spread frames with dlib instead (pip install -r requirements-dlib.txt)")
        s.add_argument("--out", required=True, help="output folder (replaced at the end, never half-written)")
        s.add_argument("--index-base", type=int, default=0, choices=(0, 1),
                       help="the number naming the first frame in the .pts file names (0; 1 for 300-VW style)")
        s.add_argument("--groups", type=int, default=12, help="K, the number of sub-trajectory groups (12)")
        s.add_argument("--seed", type=int, default=0, help="generation seed (0)")
        s.add_argument("--seconds", type=float, default=60.0, help="length of the rendered videos (60)")

    inputs(add("run", cmd_run, "track, fit our model and AR(2), generate, score, render"))
    inputs(add("report", cmd_report, "run the book's per-video notebook on VIDEO and build an HTML report"))
    s = add("annotate", cmd_annotate, "mark frames of VIDEO with dlib's 68-point landmarker")
    s.add_argument("video")
    s.add_argument("--out", required=True, help="folder of .pts files to create")
    s.add_argument("--count", type=int, default=150, help="frames to annotate (150)")
    s = add("track", cmd_track, "build an AAM from the annotations and track every frame")
    s.add_argument("video")
    s.add_argument("--annotations", required=True, help="folder of .pts files named by frame index")
    s.add_argument("--out", required=True, help="trajectory .npz to write (the AAM goes beside it)")
    s.add_argument("--index-base", type=int, default=0, choices=(0, 1),
                   help="the number naming the first frame in the .pts file names (0; 1 for 300-VW style)")
    s = add("fit", cmd_fit, "fit our behaviour model to a trajectory")
    s.add_argument("trajectory", help="a .npz written by `replicate track`")
    s.add_argument("--out", required=True, help="model base name (writes .npz and .json)")
    s.add_argument("--groups", type=int, default=12, help="K, the number of groups (12)")
    s = add("generate", cmd_generate, "sample a trajectory from a fitted behaviour model")
    s.add_argument("model", help="base name given to `replicate fit --out`")
    s.add_argument("--frames", type=int, required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--no-residuals", action="store_true", help="without the linear residual model")
    s.add_argument("--out", required=True, help=".npz to write")
    s = add("compare", cmd_compare, "Bhattacharyya overlaps of position and speed histograms")
    s.add_argument("reference", help=".npz of the reference trajectory (from track)")
    s.add_argument("generated", help=".npz of the generated trajectory (from generate)")
    s.add_argument("--pairs", choices=("upper", "all"), default="upper")
    s.add_argument("--json", action="store_true", help="print JSON")
    return p


def main(argv=None) -> int:
    # ffmpeg inside OpenCV would print its own complaint about a damaged file; ours is enough
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    args = _parser().parse_args(argv)
    try:
        args.func(args)
    except KeyboardInterrupt:
        print("replicate: interrupted; nothing was written", file=sys.stderr)
        return 130
    except (CLIError, ValueError, FileNotFoundError, IndexError, ImportError, OSError) as err:
        message = " ".join(str(err).split()) or type(err).__name__
        print(f"replicate: error: {message}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

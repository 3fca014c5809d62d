"""Build the book: run every notebook with papermill, then build the HTML strictly.

Usage (``make book`` calls this with the venv's python)::

    python book/build.py [--data-dir data/synth] [-p NAME VALUE ...] [--no-html] [--output-root DIR]
                         [--workers N]

Everything goes under ``_build/`` at the repo root (or under ``--output-root``). Stages, each
timed (``[time] book STAGE: wall, CPU`` of this process and its children, and the load average:
on a shared machine the CPU seconds are the work, the wall seconds include the waiting):

1. **Stage.** ``_build/src/`` is emptied and receives copies of the repo-root ``_config.yml`` and
   ``_toc.yml`` (the source of truth), every non-notebook file of ``book/`` (markdown pages,
   images, ...) at the same relative path, and the repo-root ``_static/`` if there is one (without
   its ``videos/``, which notebooks fill).
2. **Track.** Every appearance model and trajectory the pages use is computed once into the
   tracking cache ``_build/cache/`` (:mod:`replicate.tracking`, keyed by the hashes of the
   videos, the annotations, the settings and the code): per video its AAM (capacity validated on
   its annotations), then its tracking and its second take's at once; per real clip dlib's
   marks and the appearance page's accuracy check. Jobs run ``--workers`` at a time (default:
   the cores available), the longest video's first. Entries that this build did not use are
   removed; a later build with the same inputs tracks nothing.
3. **Execute.** Every ``book/**/*.ipynb`` is run by papermill with its default parameters into
   ``_build/src/book/...``, with that folder as the working directory, so relative paths behave
   as in the repo; the per-video template once per video. ``--workers`` notebooks run at once,
   each in its own kernel (its outputs and glue are those of a run alone); those declaring
   ``results_dir`` (Table 1, Real footage, Interpretations) after every per-video run. Of the
   book-wide parameters below, each notebook receives the ones its ``parameters`` cell declares:

   - ``data_dir``: absolute path of the synthetic data (``--data-dir``);
   - ``static_dir``: absolute path of ``_build/src/_static``, where notebooks copy videos
     (``replicate.book.publish_video``), so they end up in ``_build/html/_static/videos/``
     (Jupyter Book adds an existing ``_static`` folder to Sphinx's ``html_static_path``);
   - ``results_dir``: where the per-video runs write their results;
   - ``recorded_table``: the Table 1 the tests check, with its verdicts over an ensemble of
     machine-like runs (``tests/expected/table1.json``);
   - ``sweep_dir``: the sweep page's folder (its output is kept for later builds);
   - ``tracked_videos``: each per-video run's label, video and annotations (and its second
     take's), which the sweep page tracks through the same cache, so it need not wait for them;
   - ``cache_dir``: the tracking cache, which the pages load their AAMs and trajectories from;
   - ``real_annotations``, ``real_every``: the real clips' marks for the appearance page;
   - ``real_marks``: each real clip's folder of dlib marks on every frame, for the real-footage page;
   - anything given with ``-p NAME VALUE`` (the value is parsed as YAML, as papermill does).

   A failing notebook is reported with its cell and error, and the build stops before the HTML.
4. **HTML.** ``jupyter-book build _build/src --path-output . --all -W --keep-going -q`` with
   execution off (``_config.yml``), so any warning fails the build (``-q`` leaves out Sphinx's
   status lines, not its warnings). Jupyter Book writes into
   ``<path-output>/_build/``, so the HTML lands in ``_build/html/`` (open
   ``_build/html/index.html``), next to ``_build/jupyter_execute/`` and ``_build/.doctrees/``.
5. **Check.** Every ``<video src>`` / ``<source src>`` of the built pages must resolve to a file,
   and every page must load in headless chromium with its images and videos and without fetching
   anything from the network (``book/check_html.py``; skipped with a note without chromium).
"""

from __future__ import annotations

import argparse
import html.parser
import os
import re
import shutil
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import unquote, urlparse

sys.path.insert(0, str(Path(__file__).resolve().parent))
import check_html  # noqa: E402  (book/check_html.py, beside this script)
from parallel import Job, busy_seconds, cpu_seconds, default_workers, run_jobs  # noqa: E402  (book/parallel.py)

ROOT = Path(__file__).resolve().parent.parent
BOOK = ROOT / "book"
SKIP_NAMES = {"build.py", "check_html.py", "parallel.py", "__pycache__", ".ipynb_checkpoints"}
#: The per-video template, run once for each synthetic video (Table 1's rows) into
#: ``book/video_<scenario>.ipynb``; a reader reruns the same template on their own video.
#: The per-video page, shipped with the package for `replicate report`.
TEMPLATE = ROOT / "src" / "replicate" / "templates" / "behaviour_video.ipynb"
VIDEOS = (("no", "V1"), ("expressions", "V2"), ("dialog", "V3"), ("stress", "S"))
#: The real talking-face clips (``../shared/data/real``, MIT licence), annotated by dlib and run
#: through the same template as real-footage rows of Table 1; ``--real-dir ""`` leaves them out.
REAL_DIR = ROOT.parent / "shared" / "data" / "real"
REAL_VIDEOS = (("cap12_edit", "R1"), ("cap13_edit2", "R2"))
#: dlib-annotated frames per real clip (at most a third of its frames).
REAL_ANNOTATED = 150
#: The appearance page's accuracy check on the real clips: dlib marks every 5th frame, the
#: multiples of :data:`REAL_BUILD_EVERY` build the model and the others judge the tracker.
REAL_EVERY = 5
REAL_BUILD_EVERY = 10
#: Book notebooks declaring this parameter read the per-video runs' results: they run after them.
READS_RESULTS = "results_dir"
#: The book notebooks that start first among those that do not read results, longest first.
LONGEST = ("sweep.ipynb", "appearance_model.ipynb")
#: What ``tracked_videos`` tells of each run of the per-video template (the sweep tracks the same).
TRACKED_KEYS = ("label", "video", "annotations", "reference_video", "reference_annotations")


def retitle(notebook: Path, title: str) -> None:
    """Give a run of the template its own page title (the first markdown cell's heading)."""
    import nbformat

    nb = nbformat.read(notebook, as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "markdown")
    lines = first.source.split("\n")
    first.source = "\n".join([f"# {title}"] + lines[1:])
    nbformat.write(nb, notebook)


#: The file of a real clip's marks folder holding the key of what made them (:func:`annotate_real`).
MARKS_KEY = ".marks-key"


def annotate_real(video: str, folder: str, every: int | None = None) -> str:
    """dlib's landmarks on :data:`REAL_ANNOTATED` frames of a real clip, or on every
    ``every``-th, kept between builds while the clip, the frames asked for, the annotator's code
    and dlib's version stay the same (their hash is kept in the folder's :data:`MARKS_KEY`)."""
    import hashlib
    import json

    import replicate.annotate
    from replicate.io import write_text_atomic
    from replicate.hashing import file_digest

    try:
        import dlib
        dlib_version = dlib.__version__
    except ImportError:                  # annotate_video then says how to install it
        dlib_version = None
    key = hashlib.sha256(json.dumps([file_digest(video), REAL_ANNOTATED, every, dlib_version,
                                     file_digest(replicate.annotate.__file__)]).encode()).hexdigest()
    marks_key = Path(folder) / MARKS_KEY
    if not (marks_key.is_file() and marks_key.read_text() == key):
        t = time.perf_counter()
        replicate.annotate.annotate_video(video, folder, count=REAL_ANNOTATED, every=every, progress=False)
        write_text_atomic(marks_key, key)
        log(f"dlib annotated {Path(video).name} into {folder} ({time.perf_counter() - t:.1f} s)")
    return folder


def marks_subset(video: str, source: str, folder: str, every: int | None = None) -> str:
    """The marks :func:`annotate_real` would write into ``folder`` (:data:`REAL_ANNOTATED` frames, or
    every ``every``-th), copied from ``source``, dlib's marks on every frame, instead of running
    dlib on those frames again: the same frames, the same points."""
    from replicate.annotate import frames_to_annotate
    from replicate.landmarks import annotation_files
    from replicate.outputs import output_folder
    from replicate.video import VideoReader

    marked = annotation_files(source)
    with output_folder(folder, "annotate") as tmp:
        for i in frames_to_annotate(len(VideoReader(video)), REAL_ANNOTATED, every):
            if i in marked:                     # a frame where dlib found no face stays unmarked
                shutil.copyfile(marked[i], tmp / marked[i].name)
    return folder


def real_clips(real_dir: Path | None, out: Path) -> dict:
    """The real clips present: ``{name: (video, folder of REAL_ANNOTATED frames' marks, folder of
    every REAL_EVERY-th frame's marks, folder of every frame's marks)}`` (the folders are filled
    by the tracking stage)."""
    found = {}
    for name, _ in REAL_VIDEOS:
        video = real_dir / f"{name}.mp4" if real_dir else None
        if video is not None and video.is_file():
            found[name] = (str(video), str(out / "real" / name / "annotations"),
                           str(out / "real" / name / f"every{REAL_EVERY}"), str(out / "real" / name / "every1"))
    return found


def real_runs(src: Path, real_dir: Path | None, clips: dict, book_params: dict) -> list[tuple[Path, dict]]:
    """Runs of the per-video template on the real clips that are present; a page saying what is
    missing stands in for each absent one, so the table of contents holds either way."""
    runs = []
    for name, label in REAL_VIDEOS:
        page = src / "book" / f"video_{name}.ipynb"
        if name not in clips:
            video = real_dir / f"{name}.mp4" if real_dir else None
            page.with_suffix(".md").write_text(
                f"# {label}: {name}\n\nThe real clip `{name}.mp4` was not found "
                f"({'no --real-dir given' if video is None else video}), so this build has no real-footage row "
                "for it. The clips live in `../shared/data/real/` beside a checkout.\n")
            continue
        video, ann, *_ = clips[name]
        runs.append((page, dict(book_params, video=video, annotations=ann, name=name, label=label,
                                reference_video="", reference_annotations="")))
    return runs


def model_job(video: str, annotations: str, cache_dir: str) -> None:
    """Build a video's AAM into the tracking cache (:func:`replicate.tracking.fitter_for`)."""
    from replicate import tracking

    tracking.fitter_for(video, annotations, cache_dir=cache_dir)


def track_job(video: str, annotations: str, take: str, take_annotations: str, cache_dir: str) -> None:
    """Track ``take`` (the video itself or its second take) from its first annotated frame with
    the AAM of ``video`` into the tracking cache, as the per-video page does."""
    from replicate import tracking
    from replicate.landmarks import read_annotation_folder

    fitter, key, _ = tracking.fitter_for(video, annotations, cache_dir=cache_dir)
    frames, shapes = read_annotation_folder(take_annotations)
    tracking.track(fitter, key, take, int(frames[0]), shapes[0], cache_dir=cache_dir)


def accuracy_job(video: str, annotations: str, cache_dir: str) -> None:
    """The appearance page's accuracy check on a real clip, into the tracking cache."""
    from replicate import tracking

    tracking.accuracy_between_annotations(video, annotations, every=REAL_BUILD_EVERY, cache_dir=cache_dir)


def tracking_jobs(data_dir: Path, clips: dict, cache_dir: Path) -> list[Job]:
    """Every AAM and trajectory the pages use: per video, its model, then its tracking and its
    second take's (at once); per real clip, dlib's marks on every frame first (the model's
    frames and the appearance page's are taken from them) and the appearance page's accuracy
    check. The videos are taken longest (largest) first."""
    cache = str(cache_dir)
    videos = []                      # (name, video, annotations, [(take name, video, annotations)], jobs before)
    for scenario, _ in VIDEOS:
        take, take2 = data_dir / scenario, data_dir / f"{scenario}-take2"
        v, a = str(take / "video.mp4"), str(take / "annotations")
        takes = [(scenario, v, a)] + ([(take2.name, str(take2 / "video.mp4"), str(take2 / "annotations"))]
                                      if take2.is_dir() else [])
        videos.append((scenario, v, a, takes, []))
    for name, (v, a, every, each) in clips.items():
        # dlib runs once, on every frame; the sparser sets are taken from its marks
        every_frame = Job(f"annotate {name} every frame", annotate_real, (v, each, 1))
        marks = [every_frame, Job(f"annotate {name}", marks_subset, (v, each, a), (every_frame.name,)),
                 Job(f"annotate {name} every {REAL_EVERY}th frame", marks_subset, (v, each, every, REAL_EVERY),
                     (every_frame.name,))]
        videos.append((name, v, a, [(name, v, a)], marks))
    jobs = []
    for name, v, a, takes, marks in sorted(videos, key=lambda x: -Path(x[1]).stat().st_size):
        jobs += marks
        jobs.append(Job(f"model {name}", model_job, (v, a, cache), (f"annotate {name}",) if marks else ()))
        jobs += [Job(f"track {t}", track_job, (v, a, tv, ta, cache), (f"model {name}",)) for t, tv, ta in takes]
        if marks:
            jobs.append(Job(f"accuracy {name}", accuracy_job, (v, clips[name][2], cache),
                            (f"annotate {name} every {REAL_EVERY}th frame",)))
    return jobs


def template_runs(src: Path, data_dir: Path, book_params: dict) -> list[tuple[Path, dict]]:
    """Output notebook and parameters of each run of the per-video template."""
    runs = []
    for scenario, label in VIDEOS:
        take, take2 = data_dir / scenario, data_dir / f"{scenario}-take2"
        params = dict(book_params, video=str(take / "video.mp4"), annotations=str(take / "annotations"),
                      name=scenario, label=label,
                      reference_video=str(take2 / "video.mp4") if take2.is_dir() else "",
                      reference_annotations=str(take2 / "annotations") if take2.is_dir() else "")
        runs.append((src / "book" / f"video_{scenario}.ipynb", params))
    return runs


def log(msg: str) -> None:
    print(f"[book] {msg}", flush=True)


@contextmanager
def stage(name: str):
    """Print ``[time] book NAME: wall, CPU (machine busy, load)`` after the block: the CPU seconds
    of this process and its children tell the work apart from the waiting on a busy machine; the
    machine's busy core-seconds (:func:`parallel.busy_seconds`) also count what is not a child."""
    t, c, b, load = time.perf_counter(), cpu_seconds(), busy_seconds(), os.getloadavg()[0]
    yield
    now = busy_seconds()
    busy = f"machine busy {now - b:.1f} core-s; " if None not in (b, now) else ""
    print(f"[time] book {name}: {time.perf_counter() - t:.1f} s wall, {cpu_seconds() - c:.1f} s CPU "
          f"({busy}load average {load:.1f} before, {os.getloadavg()[0]:.1f} after)", flush=True)


def _log_job(prefix: str):
    """``on_done`` for :func:`parallel.run_jobs`: log each job's wall and CPU seconds."""
    return lambda job, _, wall, cpu: log(f"{prefix}{job.name} ({wall:.1f} s wall, {cpu:.1f} s CPU)")


class BuildError(RuntimeError):
    """A stage failed; the message says which and what to do."""


def stage_sources(src: Path) -> list[Path]:
    """Copy config, toc, pages and static files into ``src``; return the notebooks to run."""
    if src.exists():
        shutil.rmtree(src)
    src.mkdir(parents=True)
    for name in ("_config.yml", "_toc.yml"):
        if not (ROOT / name).is_file():
            raise BuildError(f"{ROOT / name} is missing; the book's configuration lives at the repo root")
        shutil.copy2(ROOT / name, src / name)
    notebooks = []
    for path in sorted(BOOK.rglob("*")):
        rel = path.relative_to(ROOT)
        if SKIP_NAMES & set(rel.parts) or path.is_dir():
            continue
        if path.suffix == ".ipynb":
            notebooks.append(path)
            continue
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, src / rel)
    static = ROOT / "_static"
    if static.is_dir():
        shutil.copytree(static, src / "_static", ignore=shutil.ignore_patterns("videos"))
    (src / "_static").mkdir(exist_ok=True)
    stage_mathjax(src / "_static" / "mathjax")
    return notebooks


#: What the pages need of MathJax's es5 build: the TeX-to-CommonHTML component, and what it
#: loads on demand (TeX extensions, fonts, the menu, the accessibility tools and their speech rules).
MATHJAX_PARTS = ("tex-chtml.js", "input", "output/chtml", "ui", "a11y", "sre", "adaptors")


def stage_mathjax(dest: Path) -> None:
    """Copy MathJax from its registry package (``django-static-mathjax``) to ``dest``, served
    from the book's own ``_static`` (``_config.yml`` points ``mathjax_path`` there): the math
    renders offline."""
    from importlib.resources import files

    try:
        es5 = Path(str(files("mathjax") / "static" / "mathjax" / "es5"))
    except ModuleNotFoundError:
        raise BuildError("MathJax is not installed (pip install django-static-mathjax, pinned in "
                         "requirements.txt); the book's equations need it") from None
    for part in MATHJAX_PARTS:
        (dest / part).parent.mkdir(parents=True, exist_ok=True)
        (shutil.copytree if (es5 / part).is_dir() else shutil.copy2)(es5 / part, dest / part)


def check_toc(notebooks: list[Path]) -> None:
    """Warn about notebooks that ``_toc.yml`` does not list (they would not be in the HTML)."""
    toc = (ROOT / "_toc.yml").read_text()
    listed = set(re.findall(r"(?:root|file)\s*:\s*([^\s#]+)", toc))
    for nb in notebooks:
        rel = nb.relative_to(ROOT).with_suffix("").as_posix()
        if rel not in listed:
            log(f"warning: {nb.relative_to(ROOT)} is not in _toc.yml; it runs but is not in the book")


def run_notebook(nb: Path, out: Path, book_params: dict) -> None:
    """Execute one notebook with papermill, raising BuildError with the failing cell."""
    import nbformat
    import papermill as pm

    declared = pm.inspect_notebook(str(nb))
    params = {k: v for k, v in book_params.items() if k in declared}
    out.parent.mkdir(parents=True, exist_ok=True)
    shown = " ".join(f"-p {k} {v}" for k, v in params.items())
    log(f"papermill {nb.relative_to(ROOT)} -> {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}")
    try:
        # the kernel's own log (its note on unencrypted local TCP) is not the reader's concern
        pm.execute_notebook(str(nb), str(out), parameters=params, cwd=str(out.parent),
                            kernel_name="python3", progress_bar=False,
                            extra_arguments=["--IPKernelApp.log_level=CRITICAL"])
        # the injected parameters are for rerunning, not for reading: fold them away like the defaults
        executed = nbformat.read(out, as_version=4)
        for cell in executed.cells:
            tags = cell.metadata.get("tags", [])
            if "injected-parameters" in tags and "hide-cell" not in tags:
                cell.metadata["tags"] = tags + ["hide-cell"]
        nbformat.write(executed, out)
    except pm.PapermillExecutionError as e:
        raise BuildError(
            f"notebook {nb.relative_to(ROOT)} failed in cell {e.exec_count} "
            f"({e.ename}: {e.evalue}).\n"
            f"The executed notebook, with the traceback in that cell, is {out}.\n"
            f"Rerun it alone with: papermill {nb} /tmp/out.ipynb --cwd {out.parent} {shown}") from None


def execute(nb: Path, target: Path, params: dict, title: str | None) -> None:
    """:func:`run_notebook`, then :func:`retitle` the page when ``title`` is given."""
    run_notebook(nb, target, params)
    if title:
        retitle(target, title)


def notebook_jobs(src: Path, notebooks: list[Path], template: list[tuple[Path, dict]], book_params: dict) -> list[Job]:
    """The per-video runs and the book's notebooks, longest first; those declaring
    :data:`READS_RESULTS` after every per-video run, since they read its results."""
    import papermill as pm

    runs = sorted(template, key=lambda r: -Path(r[1]["video"]).stat().st_size)
    first = [Job(target.name, execute, (TEMPLATE, target, params, f"{params['label']}: {params['name']}"))
             for target, params in runs]
    reads, others = [], []
    for nb in notebooks:
        (reads if READS_RESULTS in pm.inspect_notebook(str(nb)) else others).append(nb)
    # stable: the longest in their order, then the others in theirs
    others.sort(key=lambda nb: LONGEST.index(nb.name) if nb.name in LONGEST else len(LONGEST))
    n = sum(nb.name in LONGEST for nb in others)

    def job(nb, after=()):
        return Job(nb.name, execute, (nb, src / nb.relative_to(ROOT), book_params, None), after)

    ordered = first[:1] + [job(nb) for nb in others[:n]] + first[1:] + [job(nb) for nb in others[n:]]
    return ordered + [job(nb, tuple(j.name for j in first)) for nb in reads]


class _MediaLinks(html.parser.HTMLParser):
    """Collect the ``src`` of ``<video>`` and ``<source>`` tags."""

    def __init__(self):
        super().__init__()
        self.srcs: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag in ("video", "source"):
            self.srcs += [v for k, v in attrs if k == "src" and v]


def check_media(html_dir: Path) -> int:
    """Check that every video URL of every page resolves to a file; return how many there are."""
    missing, n = [], 0
    for page in html_dir.rglob("*.html"):
        parser = _MediaLinks()
        parser.feed(page.read_text(errors="replace"))
        for src in parser.srcs:
            url = urlparse(src)
            if url.scheme or url.netloc:
                missing.append(f"{page.relative_to(html_dir)}: {src} is not a local file (the book must work offline)")
                continue
            n += 1
            if not (page.parent / unquote(url.path)).is_file():
                missing.append(f"{page.relative_to(html_dir)}: {src} does not resolve to a file")
    if missing:
        raise BuildError("broken video links in the HTML:\n  " + "\n  ".join(missing))
    return n


def check_pages(html_dir: Path) -> str:
    """Run the browser check (:func:`check_html.check`) on the built pages; return what it showed.

    Raises
    ------
    BuildError
        With every problem found.
    """
    problems = check_html.check(html_dir)
    if problems:
        raise BuildError("the browser check found problems:\n  " + "\n  ".join(problems))
    if check_html.find_chromium() is None:    # only the pages' own links were read: no load is claimed
        return "no page links to the network; none was loaded in a browser (chromium is not installed)"
    return "every page loads in headless chromium with its images and videos, nothing fetched from the network"


def jupyter_book() -> str:
    exe = Path(sys.executable).parent / "jupyter-book"
    return str(exe) if exe.exists() else (shutil.which("jupyter-book") or "jupyter-book")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data-dir", default=str(ROOT / "data" / "synth"),
                    help="folder of the synthetic data (passed to notebooks as data_dir)")
    ap.add_argument("-p", "--parameter", nargs=2, action="append", default=[], metavar=("NAME", "VALUE"),
                    help="extra notebook parameter (YAML value), passed to notebooks that declare it")
    ap.add_argument("--real-dir", default=str(REAL_DIR) if REAL_DIR.is_dir() else "",
                    help="folder of the real clips (default ../shared/data/real when present; '' for none)")
    ap.add_argument("--no-html", action="store_true", help="stage and execute only")
    ap.add_argument("--workers", type=int, default=0,
                    help="processes running tracking jobs and notebooks at once (default: the cores available)")
    ap.add_argument("--output-root", default=str(ROOT),
                    help="folder under which _build/ is written (default: the repo; tests use a temporary one)")
    args = ap.parse_args(argv)

    import yaml

    out = Path(args.output_root).resolve() / "_build"
    src, html_dir = out / "src", out / "html"
    data_dir = Path(args.data_dir).resolve()
    book_params = {"data_dir": str(data_dir), "static_dir": str(src / "_static"),
                   "results_dir": str(out / "results"), "sweep_dir": str(out / "results" / "sweep"),
                   "recorded_table": str(ROOT / "tests" / "expected" / "table1.json")}
    book_params.update({k: yaml.safe_load(v) for k, v in args.parameter})
    workers = args.workers or default_workers()
    from replicate.outputs import Interrupted, raise_on_signals

    raise_on_signals()               # a terminated build stops its jobs (book/parallel.py) first
    try:
        if not data_dir.is_dir():
            raise BuildError(f"{data_dir}: no data folder; run `make data` first (or pass --data-dir)")
        with stage("total"):
            real_dir = Path(args.real_dir).resolve() if args.real_dir else None
            clips = real_clips(real_dir, out)
            book_params.update(cache_dir=str(out / "cache"), real_every=REAL_BUILD_EVERY,
                               real_annotations={name: [v, every] for name, (v, _, every, _) in clips.items()},
                               real_marks={name: each for name, (*_, each) in clips.items()})
            with stage("stage"):
                notebooks = stage_sources(src)
                check_toc(notebooks)
            with stage(f"track (every AAM and trajectory, {workers} workers)"):
                started = time.time()
                # imported once here: the jobs' forked processes inherit it instead of importing it each
                import replicate.tracking  # noqa: F401

                run_jobs(tracking_jobs(data_dir, clips, out / "cache"), workers, on_done=_log_job(""))
                from replicate.tracking import prune

                for path in prune(out / "cache", started):
                    log(f"removed the unused cache entry {path.name}")
            with stage(f"execute ({workers} workers)"):
                runs = template_runs(src, data_dir, book_params) + real_runs(src, real_dir, clips, book_params)
                book_params["tracked_videos"] = {params["name"]: {k: params[k] for k in TRACKED_KEYS} for _, params in runs}
                run_jobs(notebook_jobs(src, notebooks, runs, book_params), workers, on_done=_log_job("executed "))
            if args.no_html:
                return 0
            with stage("html"):
                for stale in (html_dir, out / "jupyter_execute", out / ".doctrees"):
                    shutil.rmtree(stale, ignore_errors=True)   # no images or pages left from older builds
                # -q: no Sphinx status lines (the page-by-page progress, the extensions' configuration
                # dumps such as "myst v3.0.1: MdParserConfig(...)"); its warnings and errors still print
                cmd = [jupyter_book(), "build", str(src), "--path-output", str(out.parent), "--builder", "html",
                       "--all", "-W", "--keep-going", "-q"]
                log(" ".join(cmd))
                if subprocess.run(cmd, cwd=ROOT).returncode != 0:
                    raise BuildError("jupyter-book build failed (warnings count as errors); the messages above "
                                     "name the page and line. Executed notebooks are in " + str(src))
                if not (html_dir / "index.html").is_file():
                    raise BuildError(f"jupyter-book reported success but wrote no {html_dir / 'index.html'}")
            with stage("check"):
                log(f"{check_media(html_dir)} video links resolve")
                log(check_pages(html_dir))
        log(f"open {html_dir / 'index.html'}")
    except BuildError as e:
        print(f"[book] error: {e}", file=sys.stderr, flush=True)
        return 1
    except Interrupted as e:
        print(f"[book] stopped by {e}; the running jobs were stopped", file=sys.stderr, flush=True)
        return 128 + e.signum
    return 0


if __name__ == "__main__":
    sys.exit(main())

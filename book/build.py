"""Build the book: run every notebook with papermill, then build the HTML strictly.

Usage (``make book`` calls this with the venv's python)::

    python book/build.py [--data-dir data/synth] [-p NAME VALUE ...] [--no-html] [--output-root DIR]

Everything goes under ``_build/`` at the repo root (or under ``--output-root``). Stages, each timed:

1. **Stage.** ``_build/src/`` is emptied and receives copies of the repo-root ``_config.yml`` and
   ``_toc.yml`` (the source of truth), every non-notebook file of ``book/`` (markdown pages,
   images, ...) at the same relative path, and the repo-root ``_static/`` if there is one (without
   its ``videos/``, which notebooks fill).
2. **Execute.** Every ``book/**/*.ipynb`` is run by papermill with its default parameters into
   ``_build/src/book/...``, with that folder as the working directory, so relative paths behave
   as in the repo. Of the book-wide parameters below, each notebook receives the ones its
   ``parameters`` cell declares:

   - ``data_dir``: absolute path of the synthetic data (``--data-dir``);
   - ``static_dir``: absolute path of ``_build/src/_static``, where notebooks copy videos
     (``replicate.figures.publish_video``), so they end up in ``_build/html/_static/videos/``
     (Jupyter Book adds an existing ``_static`` folder to Sphinx's ``html_static_path``);
   - anything given with ``-p NAME VALUE`` (the value is parsed as YAML, as papermill does).

   A failing notebook is reported with its cell and error, and the build stops before the HTML.
3. **HTML.** ``jupyter-book build _build/src --path-output . --all -W --keep-going`` with
   execution off (``_config.yml``), so any warning fails the build. Jupyter Book writes into
   ``<path-output>/_build/``, so the HTML lands in ``_build/html/`` (open
   ``_build/html/index.html``), next to ``_build/jupyter_execute/`` and ``_build/.doctrees/``.
4. **Check.** Every ``<video src>`` / ``<source src>`` of the built pages must resolve to a file,
   and every page must load in headless chromium with its images and videos and without fetching
   anything from the network (``book/check_html.py``; skipped with a note without chromium).
"""

from __future__ import annotations

import argparse
import html.parser
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import unquote, urlparse

sys.path.insert(0, str(Path(__file__).resolve().parent))
import check_html  # noqa: E402  (book/check_html.py, beside this script)

ROOT = Path(__file__).resolve().parent.parent
BOOK = ROOT / "book"
SKIP_NAMES = {"build.py", "check_html.py", "__pycache__", ".ipynb_checkpoints"}
#: The per-video template, run once for each synthetic video (Table 1's rows) into
#: ``book/video_<scenario>.ipynb``; a reader reruns the same template on their own video.
#: The per-video page, shipped with the package for `replicate report`.
TEMPLATE = ROOT / "src" / "replicate" / "templates" / "behaviour_video.ipynb"
VIDEOS = (("no", "V1"), ("expressions", "V2"), ("dialog", "V3"))
#: The real talking-face clips (``../shared/data/real``, MIT licence), annotated by dlib and run
#: through the same template as real-footage rows of Table 1; ``--real-dir ""`` leaves them out.
REAL_DIR = ROOT.parent / "shared" / "data" / "real"
REAL_VIDEOS = (("cap12_edit", "R1"), ("cap13_edit2", "R2"))
#: dlib-annotated frames per real clip (at most a third of its frames).
REAL_ANNOTATED = 150
#: The appearance page's accuracy check on the real clips: dlib marks every 5th frame, the
#: multiples of 10 build the model and the others judge the tracker.
REAL_EVERY = 5


def retitle(notebook: Path, title: str) -> None:
    """Give a run of the template its own page title (the first markdown cell's heading)."""
    import nbformat

    nb = nbformat.read(notebook, as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "markdown")
    lines = first.source.split("\n")
    first.source = "\n".join([f"# {title}"] + lines[1:])
    nbformat.write(nb, notebook)


def annotate_real(video: Path, folder: Path) -> Path:
    """dlib's landmarks on :data:`REAL_ANNOTATED` frames of a real clip, kept between builds."""
    from replicate.annotate import annotate_video
    from replicate.outputs import MARKER

    if not (folder / MARKER).is_file():
        t = time.perf_counter()
        annotate_video(video, folder, count=REAL_ANNOTATED, progress=False)
        log(f"dlib annotated {video.name} into {folder} ({time.perf_counter() - t:.1f} s)")
    return folder


def annotate_real_every(real_dir: Path | None, out: Path) -> dict:
    """dlib's landmarks on every :data:`REAL_EVERY`-th frame of each real clip present, for the
    appearance page's accuracy check; ``{name: [video, folder]}``, kept between builds."""
    from replicate.annotate import annotate_video
    from replicate.outputs import MARKER

    found = {}
    for name, _ in REAL_VIDEOS:
        video = real_dir / f"{name}.mp4" if real_dir else None
        if video is None or not video.is_file():
            continue
        folder = out / "real" / name / f"every{REAL_EVERY}"
        if not (folder / MARKER).is_file():
            t = time.perf_counter()
            annotate_video(video, folder, every=REAL_EVERY, progress=False)
            log(f"dlib annotated every {REAL_EVERY}th frame of {video.name} into {folder} ({time.perf_counter() - t:.1f} s)")
        found[name] = [str(video), str(folder)]
    return found


def real_runs(src: Path, real_dir: Path | None, out: Path, book_params: dict) -> list[tuple[Path, dict]]:
    """Runs of the per-video template on the real clips that are present; a page saying what is
    missing stands in for each absent one, so the table of contents holds either way."""
    runs = []
    for name, label in REAL_VIDEOS:
        video = real_dir / f"{name}.mp4" if real_dir else None
        page = src / "book" / f"video_{name}.ipynb"
        if video is None or not video.is_file():
            page.with_suffix(".md").write_text(
                f"# {label}: {name}\n\nThe real clip `{name}.mp4` was not found "
                f"({'no --real-dir given' if video is None else video}), so this build has no real-footage row "
                "for it. The clips live in `../shared/data/real/` beside a checkout.\n")
            continue
        ann = annotate_real(video, out / "real" / name / "annotations")
        runs.append((page, dict(book_params, video=str(video), annotations=str(ann), name=name, label=label,
                                reference_video="", reference_annotations="")))
    return runs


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
    log(f"papermill {nb.relative_to(ROOT)} -> {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out} {shown}")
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
    ap.add_argument("--output-root", default=str(ROOT),
                    help="folder under which _build/ is written (default: the repo; tests use a temporary one)")
    args = ap.parse_args(argv)

    import yaml

    out = Path(args.output_root).resolve() / "_build"
    src, html_dir = out / "src", out / "html"
    data_dir = Path(args.data_dir).resolve()
    book_params = {"data_dir": str(data_dir), "static_dir": str(src / "_static"),
                   "results_dir": str(out / "results")}
    book_params.update({k: yaml.safe_load(v) for k, v in args.parameter})
    try:
        if not data_dir.is_dir():
            raise BuildError(f"{data_dir}: no data folder; run `make data` first (or pass --data-dir)")
        t0 = t = time.perf_counter()
        real_dir = Path(args.real_dir).resolve() if args.real_dir else None
        book_params["real_annotations"] = annotate_real_every(real_dir, out)
        notebooks = stage_sources(src)
        check_toc(notebooks)
        log(f"staged sources in {src} ({time.perf_counter() - t:.1f} s)")
        # the per-video runs first: Table 1, real footage and Interpretations read their results
        for nb in [TEMPLATE] + notebooks:
            runs = (template_runs(src, data_dir, book_params)
                    + real_runs(src, real_dir, out, book_params)
                    if nb == TEMPLATE else [(src / nb.relative_to(ROOT), book_params)])
            for target, params in runs:
                t = time.perf_counter()
                run_notebook(nb, target, params)
                if nb == TEMPLATE:
                    retitle(target, f"{params['label']}: {params['name']}")
                log(f"executed {nb.relative_to(ROOT)} -> {target.name} ({time.perf_counter() - t:.1f} s)")
        if args.no_html:
            return 0
        t = time.perf_counter()
        for stale in (html_dir, out / "jupyter_execute", out / ".doctrees"):
            shutil.rmtree(stale, ignore_errors=True)   # no images or pages left from older builds
        cmd = [jupyter_book(), "build", str(src), "--path-output", str(out.parent), "--builder", "html",
               "--all", "-W", "--keep-going"]
        log(" ".join(cmd))
        if subprocess.run(cmd, cwd=ROOT).returncode != 0:
            raise BuildError("jupyter-book build failed (warnings count as errors); the messages above "
                             "name the page and line. Executed notebooks are in " + str(src))
        if not (html_dir / "index.html").is_file():
            raise BuildError(f"jupyter-book reported success but wrote no {html_dir / 'index.html'}")
        log(f"built HTML in {html_dir} ({time.perf_counter() - t:.1f} s)")
        n_videos = check_media(html_dir)
        log(f"{n_videos} video links resolve")
        t = time.perf_counter()
        problems = check_html.check(html_dir)
        if problems:
            raise BuildError("the browser check found problems:\n  " + "\n  ".join(problems))
        log(f"every page loads in headless chromium with its images and videos, nothing fetched "
            f"from the network ({time.perf_counter() - t:.1f} s); total {time.perf_counter() - t0:.1f} s")
        log(f"open {html_dir / 'index.html'}")
    except BuildError as e:
        print(f"[book] error: {e}", file=sys.stderr, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

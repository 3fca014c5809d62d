"""The book's notebook plumbing: embedded videos and Markdown tables.

Not part of the library proper, which knows nothing of notebooks: it lives in the package only
because the per-video page, ``replicate/templates/behaviour_video.ipynb``, uses it, and that
page runs from an installed wheel (``replicate report``), where only the package is importable.
The book's own notebooks use it too.
"""

from __future__ import annotations

import html
import os
import shutil
from pathlib import Path

from .errors import InputError

__all__ = ["video_html", "publish_video", "markdown_table", "findings_table", "across_machines_table", "VERDICT_MARKS"]


def video_html(src: str, width: int | None = None, caption: str | None = None):
    """An HTML5 ``<video>`` element for a notebook output.

    Parameters
    ----------
    src : str
        URL of an H.264 MP4, relative to the page (for example ``"../_static/videos/dialog.mp4"``,
        as returned by :func:`publish_video`).
    width : int, optional
        Display width in CSS pixels; by default the video's own width, capped at the page width.
    caption : str, optional
        Text shown under the video (HTML-escaped).

    Returns
    -------
    IPython.display.HTML
        ``<figure><video controls loop muted playsinline src=...></video><figcaption>...</figure>``.
    """
    from IPython.display import HTML

    style = f'width="{int(width)}"' if width else 'style="max-width: 100%"'
    tag = (f'<video controls loop muted playsinline preload="metadata" {style} '
           f'src="{html.escape(src, quote=True)}">Your browser cannot play this H.264 video; '
           f'<a href="{html.escape(src, quote=True)}">download it</a>.</video>')
    cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
    return HTML(f'<figure class="replicate-video">{tag}{cap}</figure>')


def publish_video(path, static_dir, name: str | None = None, page_dir=".") -> str:
    """Copy a video into the book's static folder and return its URL relative to the page.

    Jupyter Book 1 adds the book's ``_static`` folder to Sphinx's ``html_static_path``, so files
    copied there before the HTML build land in ``<html>/_static/``. The HTML tree mirrors the
    source tree, so the path from the page's source folder to the file is also the URL from the
    built page to the copied file.

    Parameters
    ----------
    path : str or Path
        An MP4 file.
    static_dir : str or Path
        The book's ``_static`` folder (the file goes into its ``videos/`` subfolder).
    name : str, optional
        File name in ``videos/``; by default the name of ``path``.
    page_dir : str or Path
        The folder of the page that embeds the video (a notebook runs there).

    Returns
    -------
    str
        URL of the copy relative to ``page_dir``, with forward slashes.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such video to publish")
    dest_dir = Path(static_dir) / "videos"
    dest_dir.mkdir(parents=True, exist_ok=True)
    dest = dest_dir / (name or path.name)
    if not (dest.is_file() and dest.stat().st_size == path.stat().st_size
            and dest.stat().st_mtime >= path.stat().st_mtime):
        tmp = dest.with_name(f".{dest.name}.tmp")
        shutil.copyfile(path, tmp)   # copyfile, not copy: don't carry a private 0600 mode along
        os.replace(tmp, dest)
    return Path(os.path.relpath(dest.resolve(), Path(page_dir).resolve())).as_posix()


def markdown_table(rows, header) -> str:
    """A Markdown (MyST/GFM) table, for ``IPython.display.Markdown`` in a notebook.

    Rendering it in the book needs ``nb_render_markdown_format: myst`` in ``_config.yml``.

    Parameters
    ----------
    rows : sequence of sequence
        The cells, row by row; each is converted with ``str`` (format numbers before).
    header : sequence of str
        Column titles; every row must have as many cells.

    Returns
    -------
    str
        The table, one line per row, with ``|`` in cells escaped.
    """
    header = [str(h) for h in header]
    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "\\|").replace("\n", " ") for c in cells) + " |"
    out = [line(header), "|" + "|".join("---" for _ in header) + "|"]
    for k, row in enumerate(rows):
        row = list(row)
        if len(row) != len(header):
            raise InputError(f"markdown_table: row {k} has {len(row)} cells for {len(header)} columns")
        out.append(line(row))
    return "\n".join(out)


#: How a verdict reads in a table.
VERDICT_MARKS = {"holds": "✔ holds", "fails": "✘ fails", "inconclusive": "? inconclusive"}


def findings_table(results: dict, claims: dict | None = None) -> str:
    """A Markdown table of every claim's verdict (rows) on each video (columns).

    Parameters
    ----------
    results : dict
        Column title to an :class:`~replicate.results.Evaluation`.
    claims : dict, optional
        Claim key to its text, the rows (default :data:`replicate.findings.CLAIMS`, the paper's
        and the book's claims; :data:`~replicate.findings.COMPARISONS` for those beyond the paper).

    Returns
    -------
    str
        Each cell the verdict and its margin ± standard error (:class:`replicate.findings.Finding`),
        with the part that decided a many-part claim; "–" where a video's results allow no verdict.
    """
    from .findings import CLAIMS

    found = {title: r.findings() for title, r in results.items()}
    rows = []
    for key, text in (claims or CLAIMS).items():
        cells = []
        for f in (found[title].get(key) for title in results):
            cells.append("–" if f is None else f"{VERDICT_MARKS[f.verdict]}: {f.margin:+.3f} ± {f.se:.3f}"
                         + (f" ({f.detail})" if f.detail else ""))
        rows.append([text] + cells)
    return markdown_table(rows, ["claim"] + list(results))


def across_machines_table(recorded: dict, claims: dict, titles: dict) -> tuple[str, list[str]]:
    """The recorded table's verdicts across machines (``tests/expected/table1.json``): claims
    (rows) on each recorded video (columns), with the margin's spread over the ensemble of
    machine-like runs and how many of those runs gave each verdict.

    Parameters
    ----------
    recorded : dict
        The recorded table (``verdicts``, ``ensemble_verdicts``; ``tests/table_run.py``).
    claims : dict
        Claim key to its text, the rows (:data:`replicate.findings.CLAIMS` or ``COMPARISONS``).
    titles : dict
        Recorded video name to its column title, in the columns' order (videos not recorded are left out).

    Returns
    -------
    table : str
    verdicts : list of str
        Every verdict across machines the table shows.
    """
    from .findings import combine

    shown = [v for v in titles if v in recorded["verdicts"]]
    rows, verdicts = [], []
    for key, text in claims.items():
        row = [text]
        for v in shown:
            rec = recorded["verdicts"][v].get(key)
            if rec is None:
                row.append("–")
                continue
            runs = [rec["verdict"]] + [m[v][key] for m in recorded["ensemble_verdicts"].values() if key in m[v]]
            count = combine(runs)
            row.append(f"{VERDICT_MARKS[rec['across_machines']]} (spread {rec['spread']:.3f}; "
                       + ", ".join(f"{n} {k}" for k, n in count.items() if n) + f" of {len(runs)} runs)")
            verdicts.append(rec["across_machines"])
        rows.append(row)
    return markdown_table(rows, ["claim"] + [titles[v] for v in shown]), verdicts

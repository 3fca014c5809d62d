"""Check the built book in a real headless browser (Debian's chromium).

Every page is loaded, in an iframe of a small harness page, by ``chromium --headless``; the
harness reports, per page, the images that failed to load, the videos that could not read their
metadata, the equations MathJax did not typeset, and every resource fetched over the network (the
book must work offline). A static scan
of the HTML for remote ``src``/``href`` of scripts, styles, images and media completes it.

    python book/check_html.py [_build/html]

Exits 1 and lists the problems if there are any; exits 0 with a note if chromium is missing.
"""

from __future__ import annotations

import html.parser
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HARNESS = """<!DOCTYPE html><html><body><pre id="out">running</pre><script>
const pages = %s;
function wait(ms) { return new Promise(r => setTimeout(r, ms)); }
async function check(page) {
  const frame = document.createElement('iframe');
  frame.style.width = '1200px'; frame.style.height = '800px';
  const loaded = new Promise(r => { frame.onload = r; });
  frame.src = page;
  document.body.appendChild(frame);
  await loaded;
  const doc = frame.contentDocument;
  const videos = [...doc.querySelectorAll('video')];
  for (let t = 0; t < 40 && videos.some(v => v.readyState < 1 && !v.error); t++) await wait(100);
  await wait(300);
  // MathJax typesets asynchronously: every .math element Sphinx wrote should get an mjx-container
  const maths = doc.querySelectorAll('.math').length;
  const typeset = () => doc.querySelectorAll('.math mjx-container').length;
  for (let t = 0; t < 100 && typeset() < maths; t++) await wait(100);
  const images = [...doc.images];
  const result = {
    page: page,
    images: images.length,
    bad_images: images.filter(i => !i.complete || i.naturalWidth === 0).map(i => i.getAttribute('src')),
    videos: videos.length,
    bad_videos: videos.filter(v => v.readyState < 1).map(v => (v.currentSrc || v.getAttribute('src')) + (v.error ? ' (error ' + v.error.code + ')' : '')),
    h264: videos.length ? videos[0].canPlayType('video/mp4; codecs="avc1.42E01E"') : '',
    remote: frame.contentWindow.performance.getEntriesByType('resource').map(e => e.name).filter(n => /^(https?|wss?):/.test(n)),
    title: doc.title,
    math: maths,
    typeset: typeset(),
  };
  frame.remove();
  return result;
}
(async () => {
  const report = [];
  for (const p of pages) report.push(await check(p));
  document.getElementById('out').textContent = JSON.stringify(report);
})();
</script></body></html>
"""


class _Remote(html.parser.HTMLParser):
    """Collect remote URLs that a page would fetch by itself (not plain links)."""

    FETCHING = {"script": "src", "img": "src", "video": "src", "source": "src", "iframe": "src", "audio": "src"}

    def __init__(self):
        super().__init__()
        self.urls: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        url = a.get(self.FETCHING.get(tag, ""), "") or (a.get("href", "") if tag == "link" and
                                                         a.get("rel", "") in ("stylesheet", "preload", "icon") else "")
        if re.match(r"^(https?:)?//", url or ""):
            self.urls.append(f"<{tag}> {url}")


def _load(chromium: str, html_dir: Path, pages: list[str]) -> list[dict] | None:
    """Load ``pages`` (relative to ``html_dir``) in the harness in one headless chromium: one
    report per page, or None if the harness did not finish."""
    harness = html_dir / "_browser_check.html"
    harness.write_text(HARNESS % json.dumps(pages))
    try:
        with tempfile.TemporaryDirectory() as profile:
            out = subprocess.run(
                [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--allow-file-access-from-files", "--autoplay-policy=no-user-gesture-required",
                 f"--user-data-dir={profile}", "--virtual-time-budget=120000", "--dump-dom", harness.as_uri()],
                capture_output=True, text=True, timeout=300).stdout
    finally:
        harness.unlink(missing_ok=True)
    found = re.search(r'<pre id="out">(.*?)</pre>', out, re.S)
    return json.loads(html.unescape(found.group(1))) if found and found.group(1).startswith("[") else None


def find_chromium() -> str | None:
    """The path of the chromium the check loads pages in, or None where there is none."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def check(html_dir: Path) -> list[str]:
    """Problems found in the built book (empty if none)."""
    pages = sorted(p.relative_to(html_dir).as_posix() for p in html_dir.rglob("*.html")
                   if not p.name.startswith("_") and "_static" not in p.parts
                   and p.name not in ("genindex.html", "search.html"))
    problems = []
    for page in pages:
        scan = _Remote()
        scan.feed((html_dir / page).read_text(errors="replace"))
        problems += [f"{page}: fetches {u}" for u in scan.urls]
    chromium = find_chromium()
    if chromium is None:
        if os.environ.get("CI") == "true":         # CI provides it (.ci/run): its absence is a failure
            return problems + ["chromium is not installed, so no page was loaded (apt-get install chromium)"]
        print("[check] chromium not installed (apt-get install chromium): browser check skipped", file=sys.stderr)
        return problems
    reports = _load(chromium, html_dir, pages)
    if reports is None:
        return problems + ["the browser harness did not finish (chromium printed no report)"]
    # a browser's first start can take longer to open its media stack than the harness's
    # (virtual) wait: pages whose videos read no metadata get one more load in a fresh browser
    again = [r["page"] for r in reports if r["bad_videos"]]
    if again:
        print(f"[check] loading {len(again)} page(s) again whose videos read no metadata", file=sys.stderr)
        retried = {r["page"]: r for r in _load(chromium, html_dir, again) or []}
        reports = [retried.get(r["page"], r) for r in reports]
    for r in reports:
        problems += [f"{r['page']}: image did not load: {s}" for s in r["bad_images"]]
        problems += [f"{r['page']}: video did not load: {s}" for s in r["bad_videos"]]
        problems += [f"{r['page']}: fetched from the network: {s}" for s in r["remote"]]
        if r["typeset"] < r["math"]:
            problems.append(f"{r['page']}: MathJax typeset {r['typeset']} of its {r['math']} equations")
        print(f"[check] {r['page']}: {r['images']} images, {r['videos']} videos"
              + (f" (H.264: {r['h264'] or 'no'})" if r["videos"] else "")
              + (f", {r['typeset']} of {r['math']} equations typeset" if r["math"] else ""), file=sys.stderr)
    return problems


if __name__ == "__main__":
    root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "_build" / "html").resolve()
    found = check(root)
    for p in found:
        print(f"[check] {p}", file=sys.stderr)
    sys.exit(1 if found else 0)

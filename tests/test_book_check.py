"""book/build.py's check stage: it says what it checked, and claims no browser load it did not make."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "book"))
import build  # noqa: E402
import check_html  # noqa: E402


def test_without_chromium_no_load_is_claimed(tmp_path, monkeypatch):
    monkeypatch.setattr(check_html, "find_chromium", lambda: None)
    monkeypatch.delenv("CI", raising=False)
    (tmp_path / "index.html").write_text("<html><body><p>local only</p></body></html>")
    said = build.check_pages(tmp_path)
    assert "none was loaded in a browser" in said and "loads in headless chromium" not in said
    # the links are still read without a browser: a page that fetches from the network fails
    (tmp_path / "remote.html").write_text('<html><script src="https://cdn.example.org/m.js"></script></html>')
    with pytest.raises(build.BuildError, match="remote.html: fetches <script> https://cdn.example.org/m.js"):
        build.check_pages(tmp_path)


def test_under_ci_a_missing_chromium_fails(tmp_path, monkeypatch):
    monkeypatch.setattr(check_html, "find_chromium", lambda: None)
    monkeypatch.setenv("CI", "true")
    (tmp_path / "index.html").write_text("<html><body></body></html>")
    with pytest.raises(build.BuildError, match="chromium is not installed"):
        build.check_pages(tmp_path)

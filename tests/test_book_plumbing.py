"""Tests for replicate.book, the notebooks' plumbing: video tags, published videos, Markdown tables."""

import os

import pytest

from replicate import book as plumbing


def test_video_html_contains_src():
    h = plumbing.video_html("../_static/videos/dia log.mp4", width=320, caption="a <b> c")
    s = h.data
    assert '<video controls loop muted playsinline' in s
    assert 'src="../_static/videos/dia log.mp4"' in s
    assert 'width="320"' in s
    assert "a &lt;b&gt; c" in s


def test_publish_video_copies_and_returns_relative_url(tmp_path, video):
    book = tmp_path / "book"
    page = book / "chapter"
    page.mkdir(parents=True)
    url = plumbing.publish_video(video, book / "_static", name="x.mp4", page_dir=page)
    assert url == "../_static/videos/x.mp4"
    copied = page / url
    assert copied.is_file() and copied.read_bytes() == video.read_bytes()
    assert os.stat(copied).st_mode & 0o044                       # readable by a web server
    assert plumbing.publish_video(video, book / "_static", name="x.mp4", page_dir=page) == url
    with pytest.raises(FileNotFoundError):
        plumbing.publish_video(tmp_path / "missing.mp4", book / "_static")


def test_markdown_table():
    t = plumbing.markdown_table([["a|b", 1], ["c", 2.5]], ["name", "x"])
    assert t.splitlines() == ["| name | x |", "|---|---|", "| a\\|b | 1 |", "| c | 2.5 |"]
    with pytest.raises(ValueError, match="row 0 has 1 cells for 2 columns"):
        plumbing.markdown_table([["a"]], ["name", "x"])

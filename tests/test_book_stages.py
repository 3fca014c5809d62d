"""book/build.py's stages: the notebooks start in an order that keeps both cores busy without
running a page before what it reads, and the check says what it checked, claiming no browser load
it did not make."""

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


def test_notebook_order(tmp_path):
    template = []
    for name, size in (("no", 10), ("dialog", 300), ("expressions", 20)):
        (tmp_path / f"{name}.mp4").write_bytes(b"x" * size)
        template.append((tmp_path / f"video_{name}.ipynb", {"video": str(tmp_path / f"{name}.mp4"),
                                                           "label": name, "name": name}))
    jobs = build.notebook_jobs(tmp_path, sorted(build.BOOK.glob("*.ipynb")), template, {})
    names = [j.name for j in jobs]
    runs = ("video_dialog.ipynb", "video_expressions.ipynb", "video_no.ipynb")
    # the longest first: V3's page beside the sweep (which tracks through the cache, so waits for
    # no page), then the appearance page
    assert names[:3] == ["video_dialog.ipynb", "sweep.ipynb", "appearance_model.ipynb"]
    assert [n for n in names if n in runs] == list(runs)        # the larger videos first
    after = {j.name: set(j.after) for j in jobs}
    assert after["sweep.ipynb"] == set() and after["appearance_model.ipynb"] == set()
    for reader in ("table1.ipynb", "real_footage.ipynb", "interpretations.ipynb"):
        assert after[reader] == set(runs) and names.index(reader) > max(map(names.index, runs))


def test_real_clips_marks_are_kept_until_what_made_them_changes(tmp_path, monkeypatch):
    """The build's dlib marks are redone when the clip, the frames asked for or the annotator's
    code changes, and only then."""
    import replicate.annotate

    calls = []

    def fake_annotate(video, folder, count, every, progress):
        calls.append(every)
        Path(folder).mkdir(parents=True, exist_ok=True)

    monkeypatch.setattr(replicate.annotate, "annotate_video", fake_annotate)
    monkeypatch.setattr(build, "log", lambda text: None)
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"first take")
    folder = str(tmp_path / "marks")
    for _ in range(2):
        assert build.annotate_real(str(video), folder) == folder
    assert calls == [None]
    build.annotate_real(str(video), folder, every=5)          # other frames
    build.annotate_real(str(video), folder, every=5)
    video.write_bytes(b"second take")                        # another clip
    build.annotate_real(str(video), folder, every=5)
    code = tmp_path / "annotate.py"                            # the annotator's code changed
    code.write_text(Path(replicate.annotate.__file__).read_text() + "\n# changed\n")
    monkeypatch.setattr(replicate.annotate, "__file__", str(code))
    build.annotate_real(str(video), folder, every=5)
    assert calls == [None, 5, 5, 5]


def test_the_sparse_real_marks_are_those_of_every_frame(tmp_path, monkeypatch):
    """The model's and the appearance page's marks, taken from dlib's marks on every frame, are
    the files annotate_real writes when it marks those frames itself (a frame without a face
    stays unmarked in both)."""
    import numpy as np
    import replicate.annotate
    from replicate.landmarks import write_pts
    from replicate.outputs import output_folder
    from replicate.video import VideoWriter

    video = tmp_path / "clip.mp4"
    with VideoWriter(video, 25.0, (64, 48)) as w:
        for i in range(40):
            w.write(np.full((48, 64, 3), i * 5, np.uint8))

    def fake_annotate(video, folder, count, every, progress):     # a face in every frame but 10
        with output_folder(folder, "annotate") as tmp:
            for i in replicate.annotate.frames_to_annotate(40, count, every):
                if i != 10:
                    write_pts(tmp / f"{i:06d}.pts", np.full((68, 2), float(i)) + np.arange(68)[:, None])

    monkeypatch.setattr(replicate.annotate, "annotate_video", fake_annotate)
    monkeypatch.setattr(build, "log", lambda text: None)
    each = build.annotate_real(str(video), str(tmp_path / "each"), every=1)
    for every in (None, 5):
        direct = build.annotate_real(str(video), str(tmp_path / f"direct{every}"), every=every)
        taken = build.marks_subset(str(video), each, str(tmp_path / f"taken{every}"), every)
        files = lambda folder: {p.name: p.read_bytes() for p in Path(folder).glob("*.pts")}
        assert files(taken) == files(direct) and files(taken)
    assert "000010.pts" not in files(tmp_path / "taken5") and "000005.pts" in files(tmp_path / "taken5")

"""Tracking, and its cache: a second request loads what the first computed (no model built, no frame
tracked) and hands back the same numbers; a changed video, annotation, setting or code misses it;
the book's tracking stage run twice computes nothing the second time."""

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from data_synth.generate import render_sequence
from replicate import tracking
from replicate.aam import TrackResult

ROOT = Path(__file__).resolve().parent.parent
FRAMES = 36                 # 12 annotated frames: enough to validate the capacity (10)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("cache_data")
    for scenario in ("no", "expressions", "dialog", "stress"):
        render_sequence(scenario, root / scenario, seed=1, n_frames=FRAMES, progress=False)
    render_sequence("no", root / "no-take2", seed=2, n_frames=FRAMES, progress=False)
    return root


def _same(a: TrackResult, b: TrackResult):
    for f in TrackResult.__dataclass_fields__:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


def _no_tracking(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("tracked or built a model although the cache holds the entry")

    monkeypatch.setattr(tracking, "track_from", refuse)
    monkeypatch.setattr("replicate.aam.build_from_annotations", refuse)
    monkeypatch.setattr("replicate.aam.accuracy.accuracy_between_annotations", refuse)


def test_second_request_loads_the_same_numbers_without_tracking(data, tmp_path, monkeypatch):
    v, a = data / "no" / "video.mp4", data / "no" / "annotations"
    take2 = data / "no-take2"
    uncached = tracking.track_video(v, a)
    fitter, direct, fps = uncached.fitter, uncached.result, uncached.fps
    assert uncached.key is None and not uncached.loaded
    first = tracking.track_video(v, a, cache_dir=tmp_path)
    first_take2 = tracking.track_take(first, take2 / "video.mp4", take2 / "annotations", cache_dir=tmp_path)
    first_accuracy = tracking.accuracy_between_annotations(v, a, every=6, cache_dir=tmp_path)
    assert not first.loaded and first.key and fps == first.fps
    _same(direct, first.result)                       # the cache changes no number

    _no_tracking(monkeypatch)
    again = tracking.track_video(v, a, cache_dir=tmp_path)
    assert again.loaded and again.key == first.key and again.seconds == first.seconds
    _same(first.result, again.result)
    _same(first_take2, tracking.track_take(again, take2 / "video.mp4", take2 / "annotations", cache_dir=tmp_path))
    assert tracking.accuracy_between_annotations(v, a, every=6, cache_dir=tmp_path) == first_accuracy
    assert np.array_equal(again.fitter.update_, fitter.update_)
    assert again.fitter.model.capacity_ == fitter.model.capacity_
    bg = np.full((240, 320, 3), 90, np.uint8)          # the generated videos are drawn through it
    assert np.array_equal(again.fitter.model.synthesise_colour(direct.c[3], direct.T[3], bg),
                          fitter.model.synthesise_colour(direct.c[3], direct.T[3], bg))


def test_changed_video_annotation_setting_or_code_misses(data, tmp_path, monkeypatch):
    folder = tmp_path / "no"
    shutil.copytree(data / "no", folder)
    v, a = folder / "video.mp4", folder / "annotations"
    key = tracking.track_video(v, a, cache_dir=tmp_path / "cache").key

    def fresh():
        tracked = tracking.track_video(v, a, cache_dir=tmp_path / "cache")
        assert not tracked.loaded and tracked.key != key
        return tracked.key

    pts = a / "000003.pts"                             # one landmark moved by a pixel
    lines = pts.read_text().split("\n")
    x, y = lines[3].split()
    lines[3] = f"{float(x) + 1:.3f} {y}"
    pts.write_text("\n".join(lines))
    keys = {key, fresh()}
    shutil.copy2(data / "no-take2" / "video.mp4", v)   # another video of the same length
    keys.add(fresh())
    for p in sorted(a.glob("*.pts"), reverse=True):    # the same frames, numbered from 1
        p.rename(a / f"{int(p.stem) + 1:06d}.pts")
    tracked = tracking.track_video(v, a, index_base=1, cache_dir=tmp_path / "cache")
    assert not tracked.loaded and tracked.key not in keys
    keys.add(tracked.key)
    monkeypatch.setattr(tracking, "code_digest", lambda: "another version of the code")
    tracked = tracking.track_video(v, a, index_base=1, cache_dir=tmp_path / "cache")
    assert not tracked.loaded and tracked.key not in keys


def test_book_tracking_stage_reuses_the_cache(data, tmp_path):
    sys.path.insert(0, str(ROOT / "book"))
    import build
    from parallel import run_jobs

    cache = tmp_path / "cache"
    jobs = build.tracking_jobs(data, {}, cache)
    assert {j.name for j in jobs if j.name.startswith("track")} == {
        "track dialog", "track expressions", "track no", "track no-take2", "track stress"}
    run_jobs(jobs, 2)
    entries = {p: p.stat().st_ino for p in cache.glob("*.npz")}
    assert len(entries) == 9                            # 4 models, 5 trajectories
    run_jobs(build.tracking_jobs(data, {}, cache), 2)
    # nothing recomputed: the same files, none rewritten (an atomic write makes a new inode)
    assert {p: p.stat().st_ino for p in cache.glob("*.npz")} == entries

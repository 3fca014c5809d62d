"""The replicate command: every subcommand, the pieces chained, and each bad input as one line."""

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from data_synth.generate import render_sequence
from replicate.landmarks import read_pts, write_pts
from replicate.video import write_video

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
HAS_DLIB = importlib.util.find_spec("dlib") is not None
SUBCOMMANDS = ("run", "report", "annotate", "track", "fit", "generate", "compare")


def replicate(*args):
    return subprocess.run([sys.executable, "-m", "replicate.cli", *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "no"
    render_sequence("no", out, seed=1, progress=False)
    return out


@pytest.mark.parametrize("command", (None,) + SUBCOMMANDS)
def test_help(command):
    r = replicate(*([command] if command else []), "--help")
    assert r.returncode == 0 and "usage: replicate" in r.stdout


def test_run_writes_everything(clip, tmp_path):
    out = tmp_path / "result"
    r = replicate("run", clip / "video.mp4", "--annotations", clip / "annotations", "--out", out,
                  "--seconds", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    results = json.loads((out / "results.json").read_text())
    assert results["frames"] == 317
    assert results["scores"]["ours"]["position"]["mu"] > results["scores"]["ar2"]["position"]["mu"]
    for name in ("generated-ours.mp4", "generated-ar2.mp4", "trajectories.npz", "aam.npz", "behaviour.json"):
        assert (out / name).is_file(), name
    assert not list(tmp_path.glob(".result.tmp-*"))


def test_the_pieces_chain(clip, tmp_path):
    traj, model, gen = tmp_path / "traj.npz", tmp_path / "model", tmp_path / "gen.npz"
    assert replicate("track", clip / "video.mp4", "--annotations", clip / "annotations", "--out", traj, "--quiet").returncode == 0
    assert replicate("fit", traj, "--out", model, "--groups", "8").returncode == 0
    r = replicate("generate", model, "--frames", "300", "--out", gen)
    assert r.returncode == 0, r.stderr
    with np.load(gen) as z:
        assert z["Y"].shape[0] == 300
    r = replicate("compare", traj, traj, "--json")
    assert json.loads(r.stdout)["position"]["mu"] == pytest.approx(1.0)


def bad_annotations(clip, tmp_path, case):
    folder = tmp_path / "ann"
    shutil.copytree(clip / "annotations", folder)
    files = sorted(folder.glob("*.pts"))
    if case == "count":
        write_pts(files[3], read_pts(files[3])[:50])
    elif case == "nan":
        files[4].write_text(files[4].read_text().replace(files[4].read_text().split("\n")[5], "nan 3.0"))
    elif case == "past_end":
        shutil.copy(files[0], folder / "000900.pts")
    elif case == "too_few":
        for f in files[1:]:
            f.unlink()
    return folder


@pytest.mark.parametrize("case, message", [
    ("count", "every annotation must use the same point layout"),
    ("nan", "NaN"),
    ("past_end", "names frame 900"),
    ("too_few", "at least 2 annotated frames"),
])
def test_bad_annotations(clip, tmp_path, case, message):
    out = tmp_path / "out"
    r = replicate("run", clip / "video.mp4", "--annotations", bad_annotations(clip, tmp_path, case), "--out", out, "--quiet")
    assert r.returncode == 2
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not out.exists()


def test_bad_videos(clip, tmp_path):
    ann = clip / "annotations"
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(np.random.default_rng(0).bytes(50000))
    cut = tmp_path / "cut.mp4"
    data = (clip / "video.mp4").read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    for video, message in ((tmp_path / "missing.mp4", "no such video file"), (junk, "not a readable video"),
                           (cut, "past the end")):
        out = tmp_path / "out"
        r = replicate("run", video, "--annotations", ann, "--out", out, "--quiet")
        assert r.returncode == 2, video
        assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not out.exists()


def test_too_short_to_model(tmp_path):
    short = tmp_path / "short"
    render_sequence("no", short, seed=1, n_frames=24, progress=False)
    r = replicate("run", short / "video.mp4", "--annotations", short / "annotations", "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 2 and "at least" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "o").exists()


def test_unwritable_output(clip, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = replicate("run", clip / "video.mp4", "--annotations", clip / "annotations", "--out", blocker / "out", "--quiet")
    assert r.returncode == 2 and "cannot write the output folder" in r.stderr
    r = replicate("generate", tmp_path / "nomodel", "--frames", "10", "--out", tmp_path / "x.npz")
    assert r.returncode == 2 and "missing" in r.stderr


@pytest.mark.skipif(not HAS_DLIB, reason="dlib is not installed (pip install -r requirements-dlib.txt)")
def test_video_without_a_face(tmp_path):
    grey = tmp_path / "grey.mp4"
    write_video(grey, np.full((60, 120, 160, 3), 128, np.uint8), fps=25)
    r = replicate("run", grey, "--auto-annotate", "20", "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 2 and "no face found in any of the" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.skipif(not HAS_DLIB, reason="dlib is not installed (pip install -r requirements-dlib.txt)")
@pytest.mark.skipif(not REAL.is_dir(), reason=f"the real videos are not here ({REAL} is absent)")
def test_real_footage_end_to_end(tmp_path):
    out = tmp_path / "cap13"
    r = replicate("run", REAL / "cap13_edit2.mp4", "--auto-annotate", "60", "--out", out, "--seconds", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    results = json.loads((out / "results.json").read_text())
    assert results["frames"] == 765 and len(list((out / "annotations").glob("*.pts"))) >= 50


def test_report_builds_html(clip, tmp_path):
    out = tmp_path / "report"
    r = replicate("report", clip / "video.mp4", "--annotations", clip / "annotations", "--out", out,
                  "--seconds", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    page = (out / "html" / "report.html").read_text()
    assert "Scores" in page and "<video" in page and page.count("<img") >= 4
    assert json.loads((out / "results" / "video.json").read_text())["frames"] == 317   # named after the file


def test_one_based_names_and_no_frame_zero(clip, tmp_path):
    """300-VW numbers the first frame 1; and tracking must not need frame 0 annotated."""
    import shutil as sh

    from replicate.aam.evaluate import landmark_errors
    from replicate.pipeline import track_video

    one_based = tmp_path / "one"
    one_based.mkdir()
    for f in sorted((clip / "annotations").glob("*.pts")):
        sh.copy(f, one_based / f"{int(f.stem) + 1:06d}.pts")
    truth = np.load(clip / "landmarks.npy")
    _, a, _ = track_video(clip / "video.mp4", clip / "annotations")
    _, b, _ = track_video(clip / "video.mp4", one_based, index_base=1)
    np.testing.assert_allclose(a.c, b.c)
    late = tmp_path / "late"
    sh.copytree(clip / "annotations", late)
    for f in sorted(late.glob("*.pts"))[:10]:          # the first annotated frame is now 30
        f.unlink()
    _, c, _ = track_video(clip / "video.mp4", late)
    assert len(c.c) == len(truth)
    assert landmark_errors(c.shapes, truth).mean() < 0.02          # the first 30 frames tracked backwards

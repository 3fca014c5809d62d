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
from replicate.video import write_video

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
HAS_DLIB = importlib.util.find_spec("dlib") is not None
SUBCOMMANDS = ("run", "report", "annotate", "track", "fit", "generate", "compare", "sweep")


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


def test_the_command_starts_without_the_libraries_that_compute():
    """Help and argument errors come back in a few tenths of a second: starting the command
    imports none of scipy, OpenCV, statsmodels or matplotlib (scipy took 0.9 s of the 1.06 s its
    imports once took); each command imports what it computes with."""
    heavy = ("scipy", "cv2", "statsmodels", "matplotlib")
    r = subprocess.run([sys.executable, "-c", f"import sys, replicate.cli; print(sorted({{m.split('.')[0] for m in sys.modules}} & {set(heavy)}))"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr


def test_run_writes_everything(clip, tmp_path):
    out = tmp_path / "result"
    r = replicate("run", clip / "video.mp4", "--annotations", clip / "annotations", "--out", out,
                  "--seconds", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    from replicate.results import Evaluation

    results = Evaluation.from_json(out / "results.json")
    assert results.frames == 317
    for side in ("training", "heldout"):                   # held out: the last 40%, models refitted
        s = results.table(side)
        assert s["ours"]["position"].mean > s["ar2"]["position"].mean, side
    assert results.heldout == {"kind": "split", "train_frames": 190, "heldout_frames": 127}
    for name in ("generated-ours.mp4", "generated-ar2.mp4", "trajectories.npz", "aam.npz", "ours.npz", "ar2.npz", ".replicate-output.json"):
        assert (out / name).is_file(), name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result"]
    assert results.tracking["warning"] is None and results.tracking["global_searches"] == 0
    assert results.tracking["capacity"]["how"] == "validated"
    # compare reads the run's trajectories: training against ours by default, or any by name
    traj = out / "trajectories.npz"
    ours = json.loads(replicate("compare", traj, traj, "--json").stdout)
    assert ours["position"]["mu"] == pytest.approx(results.score("training", "ours", "position").mu)
    ar2 = json.loads(replicate("compare", traj, f"{traj}:ar2", "--json").stdout)
    assert ar2["speed"]["mu"] == pytest.approx(results.score("training", "ar2", "speed").mu)
    plain = json.loads(replicate("compare", f"{traj}:training", f"{traj}:ours_no_residuals", "--json").stdout)
    assert plain["speed"]["mu"] == pytest.approx(results.score("training", "ours_no_residuals", "speed").mu)
    r = replicate("compare", traj, f"{traj}:take3")
    assert r.returncode == 2 and "'take3' is not one" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_the_pieces_chain(clip, tmp_path):
    from replicate.compare import compare
    from replicate.archives import load_tracked_fitter, load_trajectory

    traj, model, gen = tmp_path / "traj.npz", tmp_path / "model", tmp_path / "gen.npz"
    assert replicate("track", clip / "video.mp4", "--annotations", clip / "annotations", "--out", traj, "--quiet").returncode == 0
    assert replicate("fit", traj, "--out", model, "--groups", "8").returncode == 0
    r = replicate("generate", model, "--frames", "300", "--out", gen)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gen.npz", "model.npz", "traj.npz"]   # one file each
    Y, fps = load_trajectory(gen)
    assert Y.shape[0] == 300 and fps == 25
    r = replicate("compare", traj, gen, "--json")
    expected = compare(load_trajectory(traj)[0], Y)
    assert json.loads(r.stdout) == {k: {"mu": pytest.approx(v.mu), "sigma": pytest.approx(v.sigma)}
                                    for k, v in expected.items()}
    # the trajectory archive holds the AAM that tracked it: it re-encodes the tracked shapes
    fitter = load_tracked_fitter(traj)
    with np.load(traj) as z:
        assert fitter.model.n_params == z["Y"].shape[1] and z["lost"].shape == (317,)
    # running a piece again replaces its earlier result, whole
    r = replicate("generate", model, "--frames", "50", "--out", gen)
    assert r.returncode == 0 and load_trajectory(gen)[0].shape[0] == 50
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gen.npz", "model.npz", "traj.npz"]


@pytest.mark.skipif(not HAS_DLIB, reason="dlib is not installed (pip install -r requirements-dlib.txt)")
def test_video_without_a_face(tmp_path):
    grey = tmp_path / "grey.mp4"
    write_video(grey, np.full((60, 120, 160, 3), 128, np.uint8), fps=25)
    r = replicate("run", grey, "--auto-annotate", "20", "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 2 and "no face found in any of the" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.skipif(not HAS_DLIB, reason="dlib is not installed (pip install -r requirements-dlib.txt)")
@pytest.mark.skipif(not REAL.is_dir(), reason=f"the real videos are not here ({REAL} is absent)")
@pytest.mark.slow           # dlib on 60 frames, capacity validation and tracking of a real clip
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
    assert r.returncode == 0 and r.stderr == "", r.stderr          # --quiet: no kernel or ffmpeg noise
    page = (out / "html" / "report.html").read_text()
    assert "Scores" in page and "<video" in page and page.count("<img") >= 4
    assert json.loads((out / "results" / "video" / "results.json").read_text())["frames"] == 317   # named after the file


def test_one_based_names_and_no_frame_zero(clip, tmp_path):
    """300-VW numbers the first frame 1; and tracking must not need frame 0 annotated."""
    import shutil as sh

    from replicate.aam.diagnostics import landmark_errors
    from replicate.tracking import track_video

    one_based = tmp_path / "one"
    one_based.mkdir()
    for f in sorted((clip / "annotations").glob("*.pts")):
        sh.copy(f, one_based / f"{int(f.stem) + 1:06d}.pts")
    truth = np.load(clip / "landmarks.npy")
    a = track_video(clip / "video.mp4", clip / "annotations").result
    b = track_video(clip / "video.mp4", one_based, index_base=1).result
    np.testing.assert_allclose(a.c, b.c)
    late = tmp_path / "late"
    sh.copytree(clip / "annotations", late)
    for f in sorted(late.glob("*.pts"))[:10]:          # the first annotated frame is now 30
        f.unlink()
    c = track_video(clip / "video.mp4", late).result
    assert len(c.c) == len(truth)
    assert landmark_errors(c.shapes, truth).mean() < 0.02          # the first 30 frames tracked backwards


def test_losing_the_face_is_reported(clip, tmp_path):
    """Half the video without the face: the command finishes, says so in one warning line with the
    frame ranges, and records it."""
    from replicate.video import VideoReader

    frames = list(VideoReader(clip / "video.mp4"))
    blank = np.full_like(frames[0], frames[0][0, 0])
    video = tmp_path / "gone.mp4"
    write_video(video, frames[:160] + [blank] * (len(frames) - 160), fps=25)
    ann = tmp_path / "ann"
    ann.mkdir()
    for f in sorted((clip / "annotations").glob("*.pts"))[:50]:          # frames 0-147
        shutil.copy(f, ann / f.name)
    out = tmp_path / "traj.npz"
    r = replicate("track", video, "--annotations", ann, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    warning = r.stderr.strip().splitlines()
    assert len(warning) == 1 and warning[0].startswith("replicate: warning: tracking lost the face in 1")
    assert "of 317 frames" in warning[0] and "160-316" in warning[0]
    with np.load(out) as z:
        tracking = json.loads(str(z["__meta__"]))["tracking"]
        assert z["global_search"][160:].all() and not z["global_search"][:150].any()
    assert tracking["troubled_ranges"][-1] == [160, 316] and tracking["warning"] == warning[0][len("replicate: warning: "):]

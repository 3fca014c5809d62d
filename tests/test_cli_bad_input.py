"""Every bad input and mistake: one stderr line naming the file or flag, exit 2, nothing touched.

Each case runs the command in a workspace holding a video and its annotations, an earlier result
of each command, unrelated files and folders, and a real trajectory and model. After the
command, every file in the workspace must be byte-identical and no file may have appeared.
"""

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from data_synth.generate import render_sequence
from replicate.errors import InputError, NotFittedError
from replicate.landmarks import read_pts, write_pts
from replicate.outputs import MARKER
from replicate.video import VideoReader, write_video


def replicate(cwd, *args):
    return subprocess.run([sys.executable, "-m", "replicate.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """The workspace every case starts from (copied, so that a case cannot spoil another)."""
    root = tmp_path_factory.mktemp("bad-input")
    clip = root / "clip"
    render_sequence("no", clip, seed=1, progress=False)
    ws = root / "ws"
    ws.mkdir()
    shutil.copy(clip / "video.mp4", ws / "video.mp4")
    shutil.copytree(clip / "annotations", ws / "ann")
    (ws / "notes.txt").write_text("my notes\n")
    (ws / "mine").mkdir()
    (ws / "mine" / "thesis.tex").write_text("\\chapter{One}\n")
    for command in ("run", "annotate"):           # earlier results of two commands
        (ws / f"earlier-{command}").mkdir()
        (ws / f"earlier-{command}" / MARKER).write_text(json.dumps({"command": command}))
        (ws / f"earlier-{command}" / "results.json").write_text("{}")
    r = replicate(ws, "track", "video.mp4", "--annotations", "ann", "--out", "traj.npz", "--quiet")
    assert r.returncode == 0, r.stderr
    r = replicate(ws, "fit", "traj.npz", "--out", "model.npz", "--groups", "6", "--quiet")
    assert r.returncode == 0, r.stderr
    frames = list(VideoReader(ws / "video.mp4"))
    write_video(ws / "one.mp4", frames[:1], fps=25)
    write_video(ws / "grey.mp4", np.full((len(frames),) + frames[0].shape, 128, np.uint8), fps=25)
    data = (ws / "video.mp4").read_bytes()
    (ws / "cut.mp4").write_bytes(data[: len(data) // 2])
    (ws / "junk.mp4").write_bytes(np.random.default_rng(0).bytes(50000))
    render_sequence("no", root / "short", seed=1, n_frames=24, progress=False)
    shutil.copy(root / "short" / "video.mp4", ws / "short.mp4")
    return ws


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


# --- what the cases build ----------------------------------------------------------------------------

def annotations(change):
    """A copy of the annotations, changed by ``change(files, folder)``, as the folder `bad`."""
    def make(ws):
        shutil.copytree(ws / "ann", ws / "bad")
        change(sorted((ws / "bad").glob("*.pts")), ws / "bad")
    return make


def replace_line(n, text):
    def change(files, folder):
        lines = files[4].read_text().splitlines()
        lines[n - 1] = text
        files[4].write_text("\n".join(lines) + "\n")
    return change


def rewrite(source, drop=(), **entries):
    """A copy of the archive ``source`` as `bad.npz`, without ``drop``, with ``entries`` replaced
    (a dict for ``__meta__`` is merged into the JSON)."""
    def make(ws):
        with np.load(ws / source) as z:
            arrays = {k: z[k] for k in z.files if k not in drop}
        meta = json.loads(str(arrays["__meta__"]))
        for k, v in entries.items():
            if k == "meta":
                meta.update(v)
            else:
                arrays[k] = v
        arrays["__meta__"] = np.str_(json.dumps(meta) if "meta_text" not in entries else entries["meta_text"])
        arrays.pop("meta_text", None)
        np.savez(ws / "bad.npz", **arrays)
    return make


def write(name, data):
    def make(ws):
        (ws / name).write_bytes(data) if isinstance(data, bytes) else (ws / name).write_text(data)
    return make


def npy_as_npz(ws):
    np.save(ws / "bad.npy", np.arange(5.0))
    os.replace(ws / "bad.npy", ws / "bad.npz")


def symlink(target):
    def make(ws):
        (ws / "link").symlink_to(target)
    return make


def truncate(source):
    def make(ws):
        data = (ws / source).read_bytes()
        (ws / "bad.npz").write_bytes(data[: len(data) // 2])
    return make


def face_leaves(ws):
    """The clip with its last 45% grey (the face gone), annotated where the face is seen."""
    frames = list(VideoReader(ws / "video.mp4"))
    write_video(ws / "lost.mp4", frames[:174] + [np.full_like(frames[0], 128)] * (len(frames) - 174), fps=25)
    (ws / "bad").mkdir()
    for f in sorted((ws / "ann").glob("*.pts")):
        if int(f.stem) < 170:
            shutil.copy(f, ws / "bad" / f.name)


def nothing(ws):
    pass


RUN = ("run", "video.mp4", "--annotations", "ann", "--quiet", "--out")
BAD_RUN = ("run", "video.mp4", "--annotations", "bad", "--out", "new", "--quiet")
GEN = ("generate", "bad.npz", "--frames", "10", "--out", "gen.npz", "--quiet")
FIT = ("fit", "bad.npz", "--out", "m2.npz", "--quiet")

CASES = [
    # --- outputs that would destroy something -----------------------------------------------------
    ("out is the current folder", nothing, RUN + (".",), "--out .: is the current folder"),
    ("out is empty", nothing, RUN + ("",), "--out is empty"),
    ("out is the parent folder", nothing, RUN + ("..",), "--out ..: is the current folder or one of its parents"),
    ("out is the root", nothing, RUN + ("/",), "--out /: is the current folder or one of its parents"),
    ("out is the annotations", nothing, RUN + ("ann",), "--out ann: is the input ann"),
    ("out is the video", nothing, RUN + ("video.mp4",), "--out video.mp4: is the input video.mp4"),
    ("out inside the annotations", nothing, RUN + ("ann/results",), "--out ann/results: lies inside the input ann"),
    ("out links to the annotations", symlink("ann"), RUN + ("link",), "--out link: is the input ann"),
    ("out is an existing file", nothing, RUN + ("notes.txt",), "--out notes.txt: is an existing file"),
    ("out is a user's folder", nothing, RUN + ("mine",), "--out mine: exists and is not an earlier result of `replicate run`"),
    ("out is another command's result", nothing, RUN + ("earlier-annotate",),
     "--out earlier-annotate: exists and is not an earlier result of `replicate run`"),
    ("out under a file", nothing, RUN + ("notes.txt/out",), "cannot write the output folder notes.txt/out"),
    ("annotate into the current folder", nothing, ("annotate", "video.mp4", "--out", ".", "--quiet"),
     "--out .: is the current folder"),
    ("annotate into hand annotations", nothing, ("annotate", "video.mp4", "--out", "ann", "--quiet"),
     "--out ann: exists and is not an earlier result of `replicate annotate`"),
    ("report into a user's folder", nothing,
     ("report", "video.mp4", "--annotations", "ann", "--out", "mine", "--quiet"), "--out mine: exists and is not"),
    ("track over a model", nothing, ("track", "video.mp4", "--annotations", "ann", "--out", "model.npz", "--quiet"),
     "--out model.npz: exists and is not an earlier result of `replicate track`"),
    ("fit over its input", nothing, ("fit", "traj.npz", "--out", "traj.npz", "--quiet"), "--out traj.npz: is the input traj.npz"),
    ("generate over a tracked trajectory", nothing, ("generate", "model.npz", "--frames", "5", "--out", "traj.npz"),
     "--out traj.npz: exists and is not an earlier result of `replicate generate`"),
    ("generate into a folder", lambda ws: (ws / "mine.npz").mkdir(), ("generate", "model.npz", "--frames", "5", "--out", "mine.npz"),
     "--out mine.npz: is an existing folder"),
    ("generate into a missing folder", nothing, ("generate", "model.npz", "--frames", "5", "--out", "nowhere/g.npz"),
     "--out nowhere/g.npz: the folder nowhere does not exist"),
    # --- flags ---------------------------------------------------------------------------------------
    ("seconds zero", nothing, RUN + ("new", "--seconds", "0"), "argument --seconds: 0 seconds"),
    ("seconds negative", nothing, RUN + ("new", "--seconds", "-5"), "argument --seconds: -5 seconds"),
    ("seconds infinite", nothing, RUN + ("new", "--seconds", "inf"), "argument --seconds: inf seconds"),
    ("seconds nan", nothing, RUN + ("new", "--seconds", "nan"), "argument --seconds: nan seconds"),
    ("seconds not a number", nothing, RUN + ("new", "--seconds", "ten"), "argument --seconds: 'ten' is not"),
    ("groups zero", nothing, RUN + ("new", "--groups", "0"), "argument --groups: 0 is below the minimum, 1"),
    ("groups beyond the video", nothing, RUN + ("new", "--groups", "200"),
     "video.mp4: 317 frames; modelling a video needs at least 601 (3 x --groups + 1, with --groups 200)"),
    ("groups beyond the trajectory", nothing, ("fit", "traj.npz", "--out", "m2.npz", "--groups", "150"),
     "traj.npz has 317 frames; modelling its 11 parameters needs at least 451 (150 groups, set by --groups,"),
    ("groups beyond the pieces", nothing, ("fit", "traj.npz", "--out", "m2.npz", "--groups", "90"), "--groups=90"),
    ("index base 2", nothing, RUN + ("new", "--index-base", "2"), "argument --index-base: invalid choice: 2"),
    ("seed negative", nothing, ("generate", "model.npz", "--frames", "5", "--seed", "-1", "--out", "g.npz"),
     "argument --seed: -1 is below the minimum, 0"),
    ("frames zero", nothing, ("generate", "model.npz", "--frames", "0", "--out", "g.npz"), "argument --frames: 0 is below"),
    ("count zero", nothing, ("annotate", "video.mp4", "--out", "new", "--count", "0"), "argument --count: 0 is below the minimum, 2"),
    ("auto-annotate one", nothing, ("run", "video.mp4", "--auto-annotate", "1", "--out", "new"),
     "argument --auto-annotate: 1 is below the minimum, 2"),
    ("no command", nothing, (), "the following arguments are required: COMMAND"),
    ("no annotations given", nothing, ("run", "video.mp4", "--out", "new"), "one of the arguments --annotations --auto-annotate"),
    ("unknown flag", nothing, RUN + ("new", "--grups", "3"), "unrecognized arguments: --grups"),
    # --- videos --------------------------------------------------------------------------------------
    ("missing video", nothing, ("run", "missing.mp4", "--annotations", "ann", "--out", "new"), "missing.mp4: no such video file"),
    ("random bytes", nothing, ("run", "junk.mp4", "--annotations", "ann", "--out", "new"), "junk.mp4: not a readable video"),
    ("video cut in half", nothing, ("run", "cut.mp4", "--annotations", "ann", "--out", "new"), "cut.mp4: frames"),
    ("one-frame video", nothing, ("run", "one.mp4", "--annotations", "ann", "--out", "new"),
     "one.mp4: 1 frame; modelling a video needs at least 31"),
    ("too short to model", nothing, ("run", "short.mp4", "--annotations", "ann", "--out", "new"),
     "short.mp4: 24 frames; modelling a video needs at least 31"),
    ("a folder as the video", nothing, ("run", "mine", "--annotations", "ann", "--out", "new"), "mine: no such video file"),
    ("grey video, real annotations", nothing, ("run", "grey.mp4", "--annotations", "ann", "--out", "new"),
     "000000.pts: the annotated face region is flat"),
    # --- annotations ---------------------------------------------------------------------------------
    ("annotations a file", nothing, ("run", "video.mp4", "--annotations", "notes.txt", "--out", "new"),
     "notes.txt: no such annotation folder"),
    ("annotations missing", nothing, ("run", "video.mp4", "--annotations", "nope", "--out", "new"), "nope: no such annotation folder"),
    ("annotations folder empty", lambda ws: (ws / "bad").mkdir(), BAD_RUN, "bad: no .pts files"),
    ("point counts differ", annotations(lambda f, d: write_pts(f[3], read_pts(f[3])[:50])), BAD_RUN,
     "bad/000009.pts: 50 points, but bad/000000.pts has 68"),
    ("NaN coordinate", annotations(replace_line(6, "nan 3.0")), BAD_RUN, "bad/000012.pts: coordinates contain NaN"),
    ("three numbers on a line", annotations(replace_line(9, "1.0 2.0 3.0")), BAD_RUN,
     "bad/000012.pts: line 9 is not 'x y'"),
    ("truncated .pts", annotations(lambda f, d: f[4].write_text("".join(f[4].read_text().splitlines(True)[:30]))),
     BAD_RUN, "bad/000012.pts: header says n_points: 68 but 27 points follow"),
    ("truncated mid-line", annotations(lambda f, d: f[4].write_text(f[4].read_text()[:400])), BAD_RUN,
     "bad/000012.pts: line 28 is not 'x y'"),
    ("non-UTF-8 .pts", annotations(lambda f, d: f[4].write_bytes(b"version: 1\n\xff\xfe 1 2\n")), BAD_RUN,
     "bad/000012.pts: not a text .pts file"),
    ("frame past the end", annotations(lambda f, d: shutil.copy(f[0], d / "000900.pts")), BAD_RUN,
     "bad/000900.pts: names frame 900, but video.mp4 has 317 frames"),
    ("negative frame name", annotations(lambda f, d: shutil.copy(f[0], d / "-5.pts")), BAD_RUN,
     "bad/-5.pts: names frame -5; frame indices are non-negative"),
    ("two files, one frame", annotations(lambda f, d: shutil.copy(f[1], d / "frame_3.pts")), BAD_RUN, "both name frame 3"),
    ("no frame index in a name", annotations(lambda f, d: shutil.copy(f[0], d / "first.pts")), BAD_RUN,
     "bad/first.pts: the file name carries no frame index"),
    ("points on one spot", annotations(lambda f, d: write_pts(f[5], np.full((68, 2), 100.0))), BAD_RUN,
     "bad/000015.pts: its annotated points all lie on one point or line"),
    ("a folder named .pts", annotations(lambda f, d: (d / "000001.pts").mkdir()), BAD_RUN, "bad/000001.pts: Is a directory"),
    ("an empty .pts", annotations(lambda f, d: f[2].write_text("")), BAD_RUN, "bad/000006.pts: no points"),
    ("a single annotation", annotations(lambda f, d: [x.unlink() for x in f[1:]]), BAD_RUN, "at least 2 annotated frames"),
    ("points far outside the frame", annotations(lambda f, d: write_pts(f[2], read_pts(f[2]) + 900)), BAD_RUN,
     "bad/000006.pts: annotated points lie outside the 320x240 frame"),
    ("one-based names read as zero-based", annotations(lambda f, d: None),
     ("run", "video.mp4", "--annotations", "bad", "--index-base", "1", "--out", "new"),
     "bad/000000.pts: names frame 0, before the first frame (1); check --index-base"),
    # --- trajectories and models ---------------------------------------------------------------------
    ("model missing", nothing, ("generate", "nomodel", "--frames", "5", "--out", "g.npz"), "nomodel: no such file"),
    ("truncated model", truncate("model.npz"), GEN, "bad.npz: not a BehaviourModel file written by replicate"),
    ("model meta a list", rewrite("model.npz", meta_text="[1, 2]"), GEN, "bad.npz: damaged BehaviourModel archive: its __meta__"),
    ("model without an array", rewrite("model.npz", drop=("pieces",)), GEN, "bad.npz: damaged archive: no array 'pieces'"),
    ("model without a setting", rewrite("model.npz", meta={"vlmm": None}), GEN, "bad.npz: damaged BehaviourModel archive"),
    ("model with null params", rewrite("model.npz", meta={"params": None}), GEN, "bad.npz: damaged BehaviourModel archive"),
    ("model params a list", rewrite("model.npz", meta={"params": [1, 2]}), GEN, "bad.npz: damaged BehaviourModel archive"),
    (".npy renamed .npz", npy_as_npz, GEN, "bad.npz: a single .npy array"),
    ("text file as a model", write("bad.npz", "not a model\n"), GEN, "bad.npz: not a BehaviourModel file"),
    ("pickled arrays", lambda ws: np.savez(ws / "bad.npz", a=np.array([{}], dtype=object)), GEN,
     "bad.npz: not a BehaviourModel file written by replicate: it holds pickled"),
    ("a trajectory as a model", nothing, ("generate", "traj.npz", "--frames", "5", "--out", "g.npz"),
     "traj.npz: holds a 'TrackedTrajectory', not a BehaviourModel"),
    ("a model as a trajectory", nothing, ("fit", "model.npz", "--out", "m2.npz"), "model.npz: holds a 'BehaviourModel'"),
    ("fps not a scalar", rewrite("traj.npz", meta={"fps": [25, 25]}), FIT, "bad.npz: damaged trajectory: fps is [25, 25]"),
    ("fps null", rewrite("traj.npz", meta={"fps": None}), FIT, "bad.npz: damaged trajectory: fps is None"),
    ("fps zero", rewrite("traj.npz", meta={"fps": 0}), FIT, "bad.npz: damaged trajectory: fps=0 must be a number of"),
    ("fps 1e-300", rewrite("traj.npz", meta={"fps": 1e-300}), FIT, "bad.npz: damaged trajectory: fps=1e-300 must be"),
    ("constant trajectory", rewrite("traj.npz", Y=np.ones((317, 12))), FIT, "bad.npz: Y is constant"),
    ("tiny trajectory", rewrite("traj.npz", Y=1e-300 * np.random.default_rng(0).standard_normal((317, 12))), FIT,
     "bad.npz: Y's spread (RMS distance of its frames to their mean) is 3.45e-300"),
    ("huge trajectory", rewrite("traj.npz", Y=1e300 * np.random.default_rng(0).standard_normal((317, 12))), FIT,
     "bad.npz: Y's spread (RMS distance of its frames to their mean) is 3.45e+300"),
    ("complex trajectory", rewrite("traj.npz", Y=np.ones((317, 12)) * 1j), ("compare", "traj.npz", "bad.npz"),
     "bad.npz: damaged trajectory: Y of shape (317, 12) and dtype complex128"),
    ("compare two frames", rewrite("traj.npz", Y=np.zeros((2, 11))), ("compare", "traj.npz", "bad.npz"),
     "bad.npz has 2 frames; comparing speeds needs at least 3"),
    ("compare a run without ours", lambda ws: np.savez(ws / "bad.npz", training=np.zeros((50, 12)), fps=np.array(25.0)),
     ("compare", "traj.npz", "bad.npz"), "bad.npz: this run's trajectories are training; 'ours' is not one"),
    ("groups beyond the pieces names the flags", nothing, ("fit", "traj.npz", "--out", "m2.npz", "--groups", "90"),
     "lower --neighbours (more nodes)"),
    ("track into a text file's name", nothing, ("track", "video.mp4", "--annotations", "ann", "--out", "notes.txt"),
     "--out notes.txt: an archive's name ends in .npz; name it notes.npz or notes.txt.npz"),
    ("the face leaves the frame", face_leaves, ("run", "lost.mp4", "--annotations", "bad", "--out", "new", "--quiet"),
     "lost.mp4: tracking lost the face in 45% of the frames, and the trajectory cannot be modelled"),
    ("seconds minus infinity", nothing, RUN + ("new", "--seconds", "-inf"), "argument --seconds: -inf seconds"),
    ("trajectory with NaN", rewrite("traj.npz", Y=np.full((317, 12), np.nan)), FIT, "bad.npz: damaged trajectory: Y"),
    ("trajectory 1-D", rewrite("traj.npz", Y=np.zeros(317)), FIT, "bad.npz: damaged trajectory: Y of shape (317,)"),
    ("trajectory of text", rewrite("traj.npz", Y=np.array(["a", "b"])), FIT, "bad.npz: damaged trajectory"),
    ("trajectory without Y", rewrite("traj.npz", drop=("Y",)), FIT, "bad.npz: damaged archive: no array 'Y'"),
    ("truncated trajectory", truncate("traj.npz"), ("compare", "traj.npz", "bad.npz"), "bad.npz: not a TrackedTrajectory"),
    ("compare a missing file", nothing, ("compare", "traj.npz", "missing.npz"), "missing.npz: no such file"),
    ("compare different models", rewrite("traj.npz", Y=np.zeros((50, 3))), ("compare", "traj.npz", "bad.npz"),
     "parameters per frame but bad.npz has 3"),
]


@pytest.mark.slow           # a subprocess a case, each importing the package, some tracking the clip
@pytest.mark.parametrize("make, argv, message", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_touches_nothing(template, tmp_path, make, argv, message):
    ws = tmp_path / "ws"
    shutil.copytree(template, ws, symlinks=True)
    make(ws)
    before = snapshot(ws)
    r = replicate(ws, *argv)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("replicate: error: ") and message in lines[0], lines[0]
    assert snapshot(ws) == before                      # byte-identical, nothing added or removed
    assert r.stdout == ""


@pytest.fixture
def cli(monkeypatch):
    """The CLI module, for calling ``main`` in this process without its signal handlers (which
    would outlive the test and turn the test run's own SIGTERM into an exception)."""
    from replicate import cli

    monkeypatch.setattr(cli, "raise_on_signals", lambda: None)
    return cli


@pytest.mark.parametrize("error", [IndexError("index 3 is out of bounds"), KeyError("labels"),
                                   NotFittedError("this BehaviourModel is not fitted yet: call fit(Y, fps) first")])
def test_a_bug_keeps_its_traceback(cli, monkeypatch, error):
    """Only bad input (InputError), OS errors and the command's own complaints become one line:
    anything else is a bug and propagates, traceback and all."""
    def broken(args):
        raise error

    monkeypatch.setattr(cli, "cmd_compare", broken)
    with pytest.raises(type(error)):
        cli.main(["compare", "reference.npz", "generated.npz"])


def test_bad_input_is_one_line_and_status_2(cli, monkeypatch, capsys):
    def bad(args):
        raise InputError("reference.npz: not a trajectory archive")

    monkeypatch.setattr(cli, "cmd_compare", bad)
    assert cli.main(["compare", "reference.npz", "generated.npz"]) == 2
    assert capsys.readouterr().err == "replicate: error: reference.npz: not a trajectory archive\n"

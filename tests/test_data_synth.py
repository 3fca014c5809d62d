"""Tests of the synthetic talking-face generator: geometry, appearance, behaviour, output, CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest

from data_synth.behaviour import SCENARIOS
from data_synth.face import CONTROLS, EXPRESSIONS, FaceGeometry
from data_synth.generate import annotated_frames, parse_size, render_sequence, simulate
from data_synth.render import Renderer
from replicate.mesh import signed_areas
from replicate.landmarks import IBUG68_MIRROR, inter_ocular, read_annotation_folder
from replicate.video import VideoReader, video_info

SIZE = (320, 240)
FRONTAL = np.array([0, 0, 0, 0, 0, 1.0])


@pytest.fixture(scope="module")
def geometry():
    return FaceGeometry()


@pytest.fixture(scope="module")
def renderer():
    return Renderer(SIZE)


def controls(**weights):
    return np.array([weights.get(name, 0.0) for name in CONTROLS])


def project_all(geometry, c, p):
    """Landmarks of every frame, from the geometry alone (no rendering)."""
    return np.stack([geometry.project(geometry.deform(ci[: len(EXPRESSIONS)]), pi, SIZE)[0][:68]
                     for ci, pi in zip(c, p)])


# --- geometry -----------------------------------------------------------------------------------

def test_frontal_neutral_is_left_right_symmetric(geometry):
    pts, _, _ = geometry.project(geometry.neutral, FRONTAL, SIZE)
    pts = pts[:68]
    assert pts.shape == (68, 2)
    mid = SIZE[0] / 2
    mirrored = np.c_[2 * mid - pts[IBUG68_MIRROR, 0], pts[IBUG68_MIRROR, 1]]
    np.testing.assert_allclose(pts, mirrored, atol=1e-9)
    on_midline = [8, 27, 28, 29, 30, 33, 51, 57, 62, 66]
    np.testing.assert_allclose(pts[on_midline, 0], mid, atol=1e-9)


def test_landmark_layout_is_a_face(geometry):
    p = geometry.project(geometry.neutral, FRONTAL, SIZE)[0][:68]
    brow_y, eye_y, nose_y = p[17:27, 1].mean(), p[36:48, 1].mean(), p[30, 1]
    mouth_y, chin_y = p[48:68, 1].mean(), p[8, 1]
    assert brow_y < eye_y < nose_y < mouth_y < chin_y
    assert p[36, 0] < p[39, 0] < p[42, 0] < p[45, 0]          # eye corners left to right
    assert p[48, 0] < p[51, 0] < p[54, 0]                     # mouth corners
    assert 60 < inter_ocular(p) < 120                         # a face that fills the frame


def test_mesh_does_not_fold_under_any_expression(geometry):
    tri = geometry.triangles[geometry.kind == "skin"]
    for k, name in enumerate(EXPRESSIONS):
        w = np.zeros(len(EXPRESSIONS))
        w[k] = 1.2
        area = signed_areas(geometry.deform(w)[:, :2], tri)
        assert (area > 0).all(), f"{name}: {np.sum(area <= 0)} skin triangles fold over"


def test_point_in_polygon_agrees_with_matplotlib():
    from matplotlib.path import Path

    from data_synth.face import _inside

    rng = np.random.default_rng(3)
    for k in range(50):
        polygon = rng.uniform(0, 10, (rng.integers(3, 12), 2))     # self-crossing ones too
        points = rng.uniform(-1, 11, (400, 2))
        np.testing.assert_array_equal(_inside(polygon, points), Path(polygon).contains_points(points))


def test_mesh_holes_are_the_eyes_and_mouth(geometry):
    edges = {tuple(sorted(e)) for t in geometry.triangles for e in ((t[0], t[1]), (t[1], t[2]), (t[0], t[2]))}
    for ring in (range(36, 42), range(42, 48), range(60, 68)):
        r = list(ring)
        for a, b in zip(r, r[1:] + r[:1]):
            assert tuple(sorted((a, b))) in edges, f"the mesh cuts across the hole edge {a}-{b}"


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_face_stays_inside_the_frame(geometry, scenario):
    _, c, p = simulate(scenario, seed=3)
    lm = project_all(geometry, c, p)
    assert len(lm) == SCENARIOS[scenario]
    margin = 4
    assert lm[..., 0].min() > margin and lm[..., 0].max() < SIZE[0] - margin
    assert lm[..., 1].min() > margin and lm[..., 1].max() < SIZE[1] - margin


# --- appearance ---------------------------------------------------------------------------------

def polygon_pixels(frame, pts):
    import cv2

    mask = np.zeros(frame.shape[:2], np.uint8)
    cv2.fillPoly(mask, [np.round(pts).astype(np.int32)], 1)
    return frame[mask.astype(bool)].astype(float)


def test_open_mouth_shows_interior_and_teeth(renderer):
    closed, lm0 = renderer.render(controls(), FRONTAL)
    opened, lm1 = renderer.render(controls(jaw_open=1.0), FRONTAL)
    inside = polygon_pixels(opened, lm1[60:68]).mean(axis=1)
    assert len(inside) > 150
    assert (inside < 50).mean() > 0.2, "no dark mouth interior"
    assert (inside > 150).mean() > 0.05, "no teeth"
    assert len(polygon_pixels(closed, lm0[60:68])) < 0.2 * len(inside)


def test_blink_covers_the_iris(renderer):
    open_eye, lm = renderer.render(controls(), FRONTAL)
    shut, _ = renderer.render(controls(blink=1.0), FRONTAL)
    sclera = lambda f: (polygon_pixels(f, lm[36:42]).min(axis=1) > 150).mean()  # white of the eye
    assert sclera(open_eye) > 0.15
    assert sclera(shut) < 0.02
    cx, cy = np.round(lm[36:42].mean(axis=0)).astype(int)
    assert open_eye[cy, cx].mean() < 60 < shut[cy, cx].mean()       # the pupil, then the eyelid


def test_shading_follows_head_turn(renderer):
    """Lit from the upper image left: the right cheek darkens as it turns away from the light."""
    def right_cheek(yaw):
        f, lm = renderer.render(controls(), np.array([yaw, 0, 0, 0, 0, 1.0]))
        x, y = np.round((lm[14] + lm[35]) / 2).astype(int)   # follows the same patch of skin
        return f[y - 2:y + 3, x - 2:x + 3].astype(float).mean()
    assert right_cheek(-25) > right_cheek(0) > right_cheek(25)
    assert right_cheek(-25) > 1.3 * right_cheek(25)


def test_wrinkles_appear_with_surprise(renderer):
    """Texture, not only shape, changes with expression: forehead lines under raised brows."""
    neutral, lm = renderer.render(controls(), FRONTAL)
    raised, _ = renderer.render(controls(brow_raise=1.0), FRONTAL)
    x0, x1 = int(lm[19, 0]), int(lm[24, 0])
    y1 = int(lm[19:25, 1].min()) - 12
    band = lambda f: f[y1 - 15:y1, x0:x1].astype(float).mean(axis=2)
    assert band(raised).std() > 1.3 * band(neutral).std()


# --- behaviour ----------------------------------------------------------------------------------

def frames_of(actions, name, n):
    mask = np.zeros(n, bool)
    for a in actions:
        if a["action"] == name:
            mask[a["start"]:a["end"]] = True
    return mask


def test_no_scenario_swings_yaw_during_shakes(geometry):
    actions, c, p = simulate("no", seed=5)
    lm = project_all(geometry, c, p)
    # the nose tip's offset from the eye corners' midpoint, per inter-ocular distance
    turn = (lm[:, 30, 0] - lm[:, [36, 45], 0].mean(axis=1)) / inter_ocular(lm)
    shaking, pausing = frames_of(actions, "shake_no", len(c)), frames_of(actions, "pause", len(c))
    assert shaking.sum() > 100 and pausing.sum() > 50
    assert turn[shaking].std() > 4 * turn[pausing].std()
    assert sum(a["action"] == "shake_no" for a in actions) >= 3


def test_dialog_opens_the_mouth_while_talking(geometry):
    actions, c, p = simulate("dialog", seed=2, n_frames=3000)
    lm = project_all(geometry, c, p)
    gap = (lm[:, 66, 1] - lm[:, 62, 1]) / inter_ocular(lm)
    talking, listening = frames_of(actions, "talk", 3000), frames_of(actions, "listen", 3000)
    assert talking.sum() > 300 and listening.sum() > 100
    assert gap[talking].mean() > 3 * gap[listening].mean()
    assert {"talk", "listen", "blink", "glance"} <= {a["action"] for a in actions}


def test_expressions_show_their_shape(geometry):
    actions, c, p = simulate("expressions", seed=4)
    lm = project_all(geometry, c, p)
    iod = inter_ocular(lm)
    width = np.linalg.norm(lm[:, 48] - lm[:, 54], axis=1) / iod
    brows = (lm[:, 36:48, 1].mean(axis=1) - lm[:, 17:27, 1].mean(axis=1)) / iod
    neutral = ~np.any([frames_of(actions, e, len(c)) for e in ("smile", "surprise", "sad", "anger")], axis=0)
    assert width[frames_of(actions, "smile", len(c))].mean() > width[neutral].mean() + 0.03
    assert brows[frames_of(actions, "surprise", len(c))].mean() > brows[neutral].mean() + 0.03
    inner = (lm[:, [39, 42], 1].mean(axis=1) - lm[:, [21, 22], 1].mean(axis=1)) / iod
    assert inner[frames_of(actions, "anger", len(c))].mean() < inner[neutral].mean() - 0.02
    assert {"smile", "surprise", "sad", "anger"} <= {a["action"] for a in actions}


def test_instances_of_an_action_differ():
    actions, _, _ = simulate("expressions", seed=1)
    smiles = [(a["end"] - a["start"], a["params"]["amplitude"]) for a in actions if a["action"] == "smile"]
    assert len(smiles) >= 2 and len(set(smiles)) == len(smiles)


def test_same_seed_same_behaviour_other_seed_another_take():
    a1, c1, p1 = simulate("dialog", seed=7, n_frames=2000)
    a2, c2, p2 = simulate("dialog", seed=7, n_frames=2000)
    a3, c3, _ = simulate("dialog", seed=8, n_frames=2000)
    assert a1 == a2
    np.testing.assert_array_equal(c1, c2)
    np.testing.assert_array_equal(p1, p2)
    assert a1 != a3 and not np.array_equal(c1, c3)


def test_annotated_frames():
    for n in (1, 10, 317, 1069, 20000):
        f = annotated_frames(n)
        assert f[0] == 0 and f[-1] == n - 1 and len(f) <= 150
        assert np.all(np.diff(f) > 0)
    assert len(annotated_frames(20000)) == 150
    assert len(annotated_frames(317)) < 150


# --- output folder ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    out = root / "no"
    assert render_sequence("no", out, seed=11, n_frames=60, progress=False, workers=2)
    return out


def test_output_folder_contents(rendered):
    meta = json.loads((rendered / "meta.json").read_text())
    info = video_info(rendered / "video.mp4")
    assert info == {"frames": 60, "fps": 25.0, "width": 320, "height": 240}
    assert (meta["frames"], meta["fps"], meta["width"], meta["height"]) == (60, 25.0, 320, 240)
    lm = np.load(rendered / "landmarks.npy")
    assert lm.shape == (60, 68, 2) and lm.dtype == np.float32
    assert np.load(rendered / "pose.npy").shape == (60, len(meta["pose_columns"]))
    assert np.load(rendered / "controls.npy").shape == (60, len(meta["control_columns"]))
    actions = json.loads((rendered / "actions.json").read_text())
    assert all(0 <= a["start"] < a["end"] <= 60 for a in actions)
    frames, points = read_annotation_folder(rendered / "annotations")
    assert frames[0] == 0 and list(frames) == meta["annotated_frames"]
    np.testing.assert_allclose(points, lm[frames], atol=1e-3)


def test_video_matches_the_renderer(rendered):
    """The decoded video is the rendered frame up to H.264 loss, and the landmarks sit on the face."""
    _, c, p = simulate("no", seed=11, n_frames=60)
    renderer = Renderer(SIZE, noise_seed=11)
    decoded = VideoReader(rendered / "video.mp4").read([0, 30])
    psnr = lambda a, b: 10 * np.log10(255 ** 2 / np.mean((a.astype(float) - b) ** 2))
    for i, j in ((0, 30), (30, 0)):
        frame, lm = renderer.render(c[i], p[i], i)
        assert psnr(decoded[i // 30], frame) > 33          # crf 18: near transparent
        assert psnr(decoded[j // 30], frame) < 25          # and not some other frame
        np.testing.assert_allclose(lm, np.load(rendered / "landmarks.npy")[i], atol=1e-4)


def test_rendering_is_deterministic(rendered, tmp_path):
    again = tmp_path / "again"
    other = tmp_path / "other"
    render_sequence("no", again, seed=11, n_frames=60, progress=False, workers=1)
    render_sequence("no", other, seed=12, n_frames=60, progress=False, workers=1)
    np.testing.assert_array_equal(np.load(rendered / "landmarks.npy"), np.load(again / "landmarks.npy"))
    first = lambda d: VideoReader(d / "video.mp4").read([0, 59])
    np.testing.assert_array_equal(first(rendered), first(again))
    assert (rendered / "video.mp4").read_bytes() == (again / "video.mp4").read_bytes()
    assert not np.array_equal(np.load(rendered / "landmarks.npy"), np.load(other / "landmarks.npy"))
    assert not np.array_equal(first(rendered), first(other))


def test_a_threaded_process_renders_through_spawned_workers_the_same_bytes(tmp_path, monkeypatch):
    """Three segments in a pool of two, started while another thread runs (as in a test process
    or a notebook kernel, where forking can inherit a held lock and hang): the workers are
    spawned, and the folder holds what one process rendering every segment writes."""
    import threading

    from data_synth import generate
    from replicate.processes import start_method

    monkeypatch.setattr(generate, "_SEGMENT", 20)
    render_sequence("no", tmp_path / "alone", seed=11, n_frames=60, progress=False, workers=1)
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert start_method() == "spawn"
        render_sequence("no", tmp_path / "pool", seed=11, n_frames=60, progress=False, workers=2)
    finally:
        stop.set()
        thread.join()
    for name in ("video.mp4", "landmarks.npy", "meta.json"):
        assert (tmp_path / "alone" / name).read_bytes() == (tmp_path / "pool" / name).read_bytes(), name


def test_up_to_date_folder_is_left_alone(rendered):
    stamp = (rendered / "video.mp4").stat().st_mtime_ns
    assert not render_sequence("no", rendered, seed=11, n_frames=60, progress=False)
    assert (rendered / "video.mp4").stat().st_mtime_ns == stamp


def test_a_changed_encoder_or_rasteriser_renders_again(tmp_path, monkeypatch):
    """The folder's generator hash covers what decides the video's bytes beyond data_synth: the
    modules of replicate it rasterises and encodes with."""
    import data_synth.generate as generate

    out = tmp_path / "no"
    assert render_sequence("no", out, seed=3, n_frames=10, progress=False, workers=1)
    stamp = (out / "video.mp4").stat().st_mtime_ns
    with monkeypatch.context() as m:
        m.setattr(generate, "_REPLICATE_SOURCES", ("mesh.py",))
        without_the_writer = generate.generator_hash()
    assert json.loads((out / "meta.json").read_text())["generator_hash"] != without_the_writer
    monkeypatch.setattr(generate, "generator_hash", lambda: without_the_writer)
    assert render_sequence("no", out, seed=3, n_frames=10, progress=False, workers=1)
    assert (out / "video.mp4").stat().st_mtime_ns != stamp


def test_interrupted_render_keeps_the_old_folder(rendered, monkeypatch):
    import data_synth.generate as gen

    before = (rendered / "video.mp4").read_bytes()
    def fail(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(gen, "concat_videos", fail)
    with pytest.raises(KeyboardInterrupt):
        render_sequence("no", rendered, seed=11, n_frames=60, progress=False, force=True, workers=1)
    assert (rendered / "video.mp4").read_bytes() == before
    assert not list(rendered.parent.glob(".no.tmp-*"))


# --- command line -------------------------------------------------------------------------------

def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "data_synth", *args], capture_output=True, text=True)


def test_cli_renders_and_reports(tmp_path):
    r = run_cli("expressions", "--seed", "2", "--out", str(tmp_path / "e"), "--frames", "12",
                "--size", "160x120", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "rendered" in r.stdout
    assert video_info(tmp_path / "e" / "video.mp4")["width"] == 160
    r = run_cli("expressions", "--seed", "2", "--out", str(tmp_path / "e"), "--frames", "12",
                "--size", "160x120", "--quiet")
    assert "up to date" in r.stdout


@pytest.mark.parametrize("args, message", [
    (["smile"], "unknown scenario 'smile'"),
    (["no", "--size", "320by240"], "WIDTHxHEIGHT"),
    (["no", "--size", "321x240"], "even"),
    (["no", "--size", "100x200"], "wider than tall"),
    (["no", "--frames", "0"], "at least 1"),
])
def test_cli_bad_arguments(tmp_path, args, message):
    r = run_cli(args[0], "--out", str(tmp_path / "x"), *args[1:])
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "x").exists()


def test_parse_size():
    assert parse_size("640x480") == (640, 480)
    with pytest.raises(ValueError):
        parse_size("0x0")


# --- the stress scenario ------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [1, 2])          # the book's two takes
def test_stress_turns_animated_with_behaviours_that_happen_once(seed):
    """Its last 40% moves with at least twice its first 40%'s acceleration power above 5 Hz
    (the tracked trajectory, whose noise is the same throughout, shows less: the Table 1 page
    gives it), and a surprise and an anger happen once each, in the calm and the animated part."""
    from data_synth.behaviour import STRESS_CALM
    from replicate.measures import acceleration_power

    actions, c, _ = simulate("stress", seed=seed)
    n = len(c)
    assert acceleration_power(c[int(0.6 * n):], 25.0) > 2 * acceleration_power(c[:int(0.4 * n)], 25.0)
    once = {k: [a["start"] for a in actions if a["action"] == k] for k in ("surprise", "anger")}
    assert len(once["surprise"]) == len(once["anger"]) == 1
    assert once["surprise"][0] < STRESS_CALM * n < once["anger"][0]


def test_stress_annotations_carry_landmarker_noise(tmp_path):
    """The stress scenario's annotated marks sit about a pixel from the true landmarks (RMS over
    coordinates), the same every render; landmarks.npy stays true."""
    from data_synth.behaviour import ANNOTATION_NOISE

    for out in ("a", "b"):
        render_sequence("stress", tmp_path / out, seed=3, n_frames=40, progress=False, workers=1)
    frames, points = read_annotation_folder(tmp_path / "a" / "annotations")
    true = np.load(tmp_path / "a" / "landmarks.npy")[frames]
    rms = np.sqrt(np.mean((points - true) ** 2))
    assert 0.8 * ANNOTATION_NOISE["stress"] < rms < 1.2 * ANNOTATION_NOISE["stress"]
    np.testing.assert_array_equal(points, read_annotation_folder(tmp_path / "b" / "annotations")[1])

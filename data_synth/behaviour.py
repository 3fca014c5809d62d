"""Behaviour of the synthetic speaker: action timelines and the per-frame controls they produce.

An action has an onset, an apex and an offset whose durations and amplitudes are drawn afresh
for every instance, so no two smiles are alike. Three scenarios match the paper's videos:

- ``no``: head shakes of a few swings, separated by pauses (highly structured);
- ``expressions``: smile, surprise, sadness and anger one after another, each returning to
  neutral (structured);
- ``dialog``: a semi-Markov chain over talking, listening, nods, smiles, brow raises, shakes and
  sad looks, with blinks and glances laid over it (loosely structured).
- ``stress``: the dialog's kind of chain, hard in the ways real footage is: calm for its first
  :data:`STRESS_CALM` (listening, slow small talk, nods), animated after (fast wide talk, shakes,
  brow raises), with a surprise and an anger that happen once each, and annotations that carry
  tracking-like noise (:data:`ANNOTATION_NOISE`). Not one of the paper's videos: Table 1's
  stress row.

Every scenario also has blinks and a slow idle drift of the head.
"""

from __future__ import annotations

import numpy as np

from .face import CONTROLS, POSE_COLUMNS

__all__ = ["SCENARIOS", "make_timeline", "controls_from_timeline"]

#: Default length in frames of each scenario (the paper's V1, V2, V3 at 25 fps).
SCENARIOS = {"no": 317, "expressions": 1069, "dialog": 20000, "stress": 3000}
#: Standard deviation (pixels) of the noise added to a scenario's annotated landmarks, as an
#: automatic landmarker's marks carry (dlib's moved by about a pixel on the real clips).
ANNOTATION_NOISE = {"stress": 1.0}
#: The share of the stress scenario that is calm.
STRESS_CALM = 0.45

_C = {name: i for i, name in enumerate(CONTROLS)}
_P = {name: i for i, name in enumerate(POSE_COLUMNS)}
_VISEMES = ("open", "lips_round", "lips_wide", "lips_press")
_EXPRESSION_POSE = {"smile": (0.0, 3.0), "surprise": (-4.0, 0.0), "sad": (5.0, -2.0),
                    "anger": (3.0, 0.0), "brow_raise": (-2.0, 0.0)}   # (pitch, roll) in degrees that go with each
# dialog: the primary actions, their durations (s) and the transition probabilities between them
_DIALOG_DURATION = {"talk": (1.2, 5.0), "listen": (0.6, 3.0), "nod": (0.6, 1.6),
                    "smile": (1.2, 3.0), "brow_raise": (0.8, 1.8), "shake_no": (0.6, 1.4),
                    "sad": (1.5, 3.0)}
_DIALOG_NEXT = {
    "talk": {"listen": .35, "nod": .15, "smile": .15, "brow_raise": .15, "talk": .1,
             "shake_no": .05, "sad": .05},
    "listen": {"talk": .5, "nod": .2, "smile": .15, "brow_raise": .1, "shake_no": .05},
    "nod": {"talk": .5, "listen": .3, "smile": .2},
    "smile": {"talk": .5, "listen": .3, "nod": .2},
    "brow_raise": {"talk": .6, "listen": .3, "smile": .1},
    "shake_no": {"talk": .6, "listen": .4},
    "sad": {"talk": .5, "listen": .5},
}


def _seconds(rng, lo, hi, fps) -> int:
    return max(1, int(round(rng.uniform(lo, hi) * fps)))


def _expression(rng, name, start, fps, amplitude=(0.65, 1.0), apex=(0.6, 1.4)) -> dict:
    onset, hold, offset = _seconds(rng, .3, .6, fps), _seconds(rng, *apex, fps), _seconds(rng, .3, .6, fps)
    pitch, roll = _EXPRESSION_POSE.get(name, (0.0, 0.0))
    sign = rng.choice([-1, 1])
    return dict(action=name, start=start, end=start + onset + hold + offset,
                params=dict(amplitude=round(rng.uniform(*amplitude), 3), onset=onset, offset=offset,
                            pitch_deg=round(pitch * rng.uniform(.5, 1.2), 2),
                            roll_deg=round(sign * roll * rng.uniform(.5, 1.2), 2)))


def _shake(rng, start, fps) -> dict:
    freq, swings = rng.uniform(1.6, 2.4), int(rng.integers(3, 7))
    length = int(round(swings / (2 * freq) * fps))
    return dict(action="shake_no", start=start, end=start + length,
                params=dict(amplitude_deg=round(rng.uniform(14, 26), 2), frequency_hz=round(freq, 3),
                            swings=swings, decay=round(rng.uniform(.75, .95), 3),
                            onset=_seconds(rng, .06, .12, fps), offset=_seconds(rng, .08, .16, fps)))


def _nod(rng, start, fps, length) -> dict:
    return dict(action="nod", start=start, end=start + length,
                params=dict(amplitude_deg=round(rng.uniform(5, 11), 2), frequency_hz=round(rng.uniform(1.5, 2.5), 3),
                            onset=_seconds(rng, .08, .15, fps), offset=_seconds(rng, .15, .3, fps)))


def _talk(rng, start, fps, length, rate=(3.5, 5.5), jaw=(.12, .5)) -> dict:
    rate = rng.uniform(*rate)
    syllables, t = [], 0
    while t < length:
        n = max(2, int(round(fps / rate * rng.uniform(.7, 1.3))))
        viseme = _VISEMES[rng.choice(4, p=[.4, .2, .25, .15])]
        syllables.append([t, n, round(rng.uniform(*jaw), 3), viseme, round(rng.uniform(.5, 1.0), 3)])
        t += n
    return dict(action="talk", start=start, end=start + length,
                params=dict(rate_hz=round(rate, 3), syllables=syllables))


#: The chains' states that are a listening pause or a movement of the head (:func:`_head_action`).
_HEAD_ACTIONS = ("listen", "nod", "shake_no")


def _head_action(rng, state: str, t: int, fps: float, length: int) -> dict:
    """A listening pause of ``length`` frames, a nod of ``length`` frames, or a head shake (its own length)."""
    if state == "listen":
        return dict(action="listen", start=t, end=t + length, params={})
    return _nod(rng, t, fps, length) if state == "nod" else _shake(rng, t, fps)


def _overlays(rng, n_frames, fps, glances: bool) -> list[dict]:
    """Blinks (about every 3.5 s) and, optionally, glances (about every 8 s)."""
    out = []
    t = _seconds(rng, .5, 3.0, fps)
    while t < n_frames:
        close, opening = int(rng.integers(2, 4)), int(rng.integers(3, 6))
        out.append(dict(action="blink", start=t, end=t + close + opening,
                        params=dict(onset=close, offset=opening)))
        t += close + opening + int(rng.exponential(3.0 * fps)) + int(0.4 * fps)
    t = _seconds(rng, 2, 8, fps)
    while glances and t < n_frames:
        side = rng.choice([-1, 1])
        onset, hold, offset = _seconds(rng, .15, .3, fps), _seconds(rng, .3, 1.2, fps), _seconds(rng, .2, .4, fps)
        out.append(dict(action="glance", start=t, end=t + onset + hold + offset,
                        params=dict(gaze_x=round(side * rng.uniform(.05, .09), 3),
                                    gaze_y=round(rng.uniform(-.03, .03), 3),
                                    yaw_deg=round(side * rng.uniform(3, 9), 2), onset=onset, offset=offset)))
        t += onset + hold + offset + int(rng.exponential(8 * fps))
    return out


# stress: the calm and the animated part's durations (s), talk and transitions
_CALM_DURATION = {"listen": (2.0, 5.0), "talk": (1.5, 4.0), "nod": (0.8, 1.6)}
_CALM_NEXT = {"listen": {"talk": .7, "nod": .2, "listen": .1}, "talk": {"listen": .4, "nod": .2, "talk": .4},
              "nod": {"listen": .5, "talk": .5}}
_BUSY_DURATION = {"talk": (1.0, 3.0), "listen": (0.4, 1.0), "nod": (0.6, 1.2), "shake_no": (0.6, 1.4),
                  "brow_raise": (0.8, 1.5)}
_BUSY_NEXT = {"talk": {"shake_no": .1, "nod": .2, "brow_raise": .2, "talk": .3, "listen": .2},
              "listen": {"talk": .7, "shake_no": .1, "nod": .2},
              "nod": {"talk": .8, "shake_no": .2}, "shake_no": {"talk": .8, "nod": .2},
              "brow_raise": {"talk": .9, "shake_no": .1}}


def _stress(rng, t: int, n_frames: int, fps: float) -> list[dict]:
    """The stress scenario's actions from frame ``t``: calm, then animated, with a surprise in the
    calm part and an anger in the animated one, each the only one of its kind."""
    calm_end = int(STRESS_CALM * n_frames)
    once = {"surprise": int(rng.integers(calm_end // 4, 3 * calm_end // 4)),
            "anger": int(rng.integers(calm_end + (n_frames - calm_end) // 4, calm_end + 3 * (n_frames - calm_end) // 4))}
    acts, state = [], "listen"
    while t < n_frames:
        due = [k for k, at in once.items() if t >= at]
        if due:
            acts.append(_expression(rng, due[0], t, fps, (.8, 1.0), (.8, 1.4)))
            del once[due[0]]
        else:
            calm = t < calm_end
            length = _seconds(rng, *(_CALM_DURATION if calm else _BUSY_DURATION)[state], fps)
            if state == "talk":
                acts.append(_talk(rng, t, fps, length, *(((3.0, 4.0), (.06, .2)) if calm else ((4.5, 5.5), (.2, .45)))))
            elif state in _HEAD_ACTIONS:
                acts.append(_head_action(rng, state, t, fps, length))
            else:
                acts.append(_expression(rng, state, t, fps, (.6, 1.0), (.2, .6)))
            nxt = (_CALM_NEXT if max(a["end"] for a in acts) < calm_end else _BUSY_NEXT).get(state, {"talk": 1.0})
            state = str(rng.choice(list(nxt), p=list(nxt.values())))
        t = max(a["end"] for a in acts)
    return acts


def make_timeline(scenario: str, n_frames: int, fps: float, rng: np.random.Generator) -> list[dict]:
    """Draw the action timeline of a scenario.

    Parameters
    ----------
    scenario : {"no", "expressions", "dialog", "stress"}
    n_frames : int
        Length of the sequence.
    fps : float
        Frame rate.
    rng : numpy.random.Generator

    Returns
    -------
    list of dict
        ``{"action", "start", "end", "params"}``, frame ranges ``[start, end)`` clipped to the
        sequence, sorted by start.
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
    acts: list[dict] = []
    t = _seconds(rng, .4, .8, fps)
    if scenario == "no":
        while t < n_frames:
            acts.append(_shake(rng, t, fps))
            pause = _seconds(rng, .5, 1.3, fps)
            acts.append(dict(action="pause", start=acts[-1]["end"], end=acts[-1]["end"] + pause, params={}))
            t = acts[-1]["end"]
    elif scenario == "expressions":
        cycle: list[str] = []
        while t < n_frames:
            if not cycle:
                cycle = list(rng.permutation(["smile", "surprise", "sad", "anger"]))
            acts.append(_expression(rng, cycle.pop(), t, fps))
            t = acts[-1]["end"] + _seconds(rng, .4, 1.0, fps)
    elif scenario == "stress":
        acts += _stress(rng, t, n_frames, fps)
    else:
        state = "listen"
        while t < n_frames:
            length = _seconds(rng, *_DIALOG_DURATION[state], fps)
            if state == "talk":
                acts.append(_talk(rng, t, fps, length))
                if rng.random() < .2:   # a smile while talking
                    acts.append(_expression(rng, "smile", t + length // 4, fps, (.3, .6), (.3, .8)))
            elif state in _HEAD_ACTIONS:
                acts.append(_head_action(rng, state, t, fps, length))
            elif state == "brow_raise":
                acts.append(_expression(rng, "brow_raise", t, fps, (.5, .9), (.2, .8)))
            else:
                acts.append(_expression(rng, state, t, fps, (.5, 1.0), (.5, 1.5)))
            t = max(a["end"] for a in acts)
            nxt = _DIALOG_NEXT[state]
            state = rng.choice(list(nxt), p=list(nxt.values()))
    acts += _overlays(rng, n_frames, fps, glances=scenario in ("dialog", "stress"))
    acts = [dict(a, end=min(a["end"], n_frames)) for a in acts if a["start"] < n_frames]
    return sorted(acts, key=lambda a: (a["start"], a["action"]))


def _envelope(length: int, onset: int, offset: int) -> np.ndarray:
    """Smooth ramps up over ``onset`` frames and down over ``offset`` frames, 1 in between."""
    t = np.arange(length, dtype=float)
    up = np.clip((t + 1) / max(onset, 1), 0, 1)
    down = np.clip((length - t) / max(offset, 1), 0, 1)
    r = np.minimum(up, down)
    return r * r * (3 - 2 * r)


def _bump(length: int) -> np.ndarray:
    """A raised cosine over ``length`` frames."""
    return 0.5 - 0.5 * np.cos(2 * np.pi * (np.arange(length) + 0.5) / length)


def controls_from_timeline(actions: list[dict], n_frames: int, fps: float,
                           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Turn a timeline into per-frame controls and pose, with an idle drift of the head.

    Parameters
    ----------
    actions : list of dict
        From :func:`make_timeline` (its full, unclipped ranges are recomputed where needed).
    n_frames : int
    fps : float
    rng : numpy.random.Generator
        Draws the idle drift.

    Returns
    -------
    controls : (n_frames, len(CONTROLS)) float32 ndarray
    pose : (n_frames, len(POSE_COLUMNS)) float32 ndarray
    """
    c = np.zeros((n_frames, len(CONTROLS)))
    p = np.zeros((n_frames, len(POSE_COLUMNS)))
    p[:, _P["scale"]] = 1.0
    for a in actions:
        s, e, q = a["start"], a["end"], a["params"]
        n = e - s
        t = np.arange(n) / fps
        kind = a["action"]
        if kind == "shake_no":
            env = _envelope(n, q["onset"], q["offset"])
            swing = q["decay"] ** (2 * q["frequency_hz"] * t)
            p[s:e, _P["yaw_deg"]] += q["amplitude_deg"] * env * swing * np.sin(2 * np.pi * q["frequency_hz"] * t)
            p[s:e, _P["pitch_deg"]] += 1.5 * env
        elif kind == "nod":
            env = _envelope(n, q["onset"], q["offset"])
            p[s:e, _P["pitch_deg"]] += q["amplitude_deg"] * env * np.sin(2 * np.pi * q["frequency_hz"] * t) ** 2
        elif kind in ("smile", "sad", "surprise", "anger", "brow_raise"):
            env = _envelope(n, q["onset"], q["offset"])
            c[s:e, _C[kind]] += q["amplitude"] * env
            p[s:e, _P["pitch_deg"]] += q["pitch_deg"] * env
            p[s:e, _P["roll_deg"]] += q["roll_deg"] * env
        elif kind == "talk":
            for t0, length, jaw, viseme, amp in q["syllables"]:
                lo, hi = s + t0, min(s + t0 + int(length * 1.3), n_frames, e + 3)
                if lo >= hi:
                    continue
                bump = _bump(int(length * 1.3))[: hi - lo]
                c[lo:hi, _C["jaw_open"]] += jaw * bump
                if viseme != "open":
                    c[lo:hi, _C[viseme]] += amp * bump
                p[lo:hi, _P["pitch_deg"]] += 2.0 * jaw * bump     # the head bobs with stress
        elif kind == "blink":
            c[s:e, _C["blink"]] += _envelope(n, q["onset"], q["offset"])
        elif kind == "glance":
            env = _envelope(n, q["onset"], q["offset"])
            c[s:e, _C["gaze_x"]] += q["gaze_x"] * env
            c[s:e, _C["gaze_y"]] += q["gaze_y"] * env
            p[s:e, _P["yaw_deg"]] += q["yaw_deg"] * env
    # idle drift: smooth noise, a few degrees and pixels
    from scipy.ndimage import gaussian_filter1d

    drift = gaussian_filter1d(rng.standard_normal((n_frames + 200, 6)), 1.2 * fps, axis=0, mode="wrap")[100:-100]
    drift /= drift.std(axis=0) + 1e-12
    p += drift * [1.5, 1.2, 1.0, 3.0, 2.0, 0.015]
    n_expr = _C["gaze_x"]
    c[:, :n_expr] = np.clip(c[:, :n_expr], 0, 1.2)
    c[:, _C["blink"]] = np.clip(c[:, _C["blink"]], 0, 1)
    return c.astype(np.float32), p.astype(np.float32)

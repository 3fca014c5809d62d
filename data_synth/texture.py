"""Procedural textures of the synthetic face: the atlas the renderer samples from.

The atlas is a frontal, neutral picture of the head in face units scaled by :data:`ATLAS_SCALE`
pixels per unit. Its left half is the skin, brows, lips and hair; its right half, shifted by
:attr:`Atlas.hole_shift` pixels, holds what is seen through the eye and mouth holes (eyeballs,
mouth interior with teeth), sampled rigidly with the head so that it does not stretch with the
lids and lips. The identity is fixed: textures use their own seed, not the sequence's.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .face import FaceGeometry, depth

__all__ = ["ATLAS_SCALE", "Atlas", "make_atlas", "make_background"]

ATLAS_SCALE = 64.0                     # atlas pixels per face unit
_X_RANGE, _Y_RANGE = (-1.95, 1.95), (-2.65, 2.2)
_IDENTITY_SEED = 20040517              # the same person in every take
#: The wrinkle channel of :attr:`Atlas.wrinkles` that each expression deepens.
WRINKLE_DRIVERS = {"smile": 0, "surprise": 1, "brow_raise": 1, "anger": 2}


@dataclass
class Atlas:
    """Texture maps of the head, all ``(height, width, 3)`` float32.

    Attributes
    ----------
    albedo : ndarray
        BGR reflectance in [0, 1].
    normals : ndarray
        Unit surface normals (x, y, z) of the frontal head; (0, 0, 1) in the hole half.
    wrinkles : ndarray
        Darkening in [0, 1] of the nasolabial folds and crow's feet, the forehead lines and the
        frown furrow, at full expression (see :data:`WRINKLE_DRIVERS`).
    hole_shift : float
        Horizontal offset, in atlas pixels, of the hole half.
    """

    albedo: np.ndarray
    normals: np.ndarray
    wrinkles: np.ndarray
    hole_shift: float

    @staticmethod
    def to_pixels(xy: np.ndarray) -> np.ndarray:
        """Face-unit (x, y) to atlas pixel (column, row) coordinates."""
        return (np.asarray(xy)[..., :2] - (_X_RANGE[0], _Y_RANGE[0])) * ATLAS_SCALE


def _noise(rng, shape, sigma) -> np.ndarray:
    """Gaussian-blurred white noise with unit standard deviation."""
    n = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma)
    return n / (n.std() + 1e-9)


def _poly_mask(shape, points_px, blur=1.0, closed=True, thickness=0) -> np.ndarray:
    """A soft float mask of a filled polygon (``thickness=0``) or a polyline."""
    m = np.zeros(shape, np.float32)
    pts = np.round(points_px * 16).astype(np.int32)
    if thickness:
        cv2.polylines(m, [pts], closed, 1.0, int(round(thickness)), cv2.LINE_AA, shift=4)
    else:
        cv2.fillPoly(m, [pts], 1.0, cv2.LINE_AA, shift=4)
    return cv2.GaussianBlur(m, (0, 0), blur) if blur else m


def _smooth_curve(points: np.ndarray, n: int = 40) -> np.ndarray:
    """A curve through ``points`` (k, 2), resampled at ``n`` points (quadratic B-spline-like)."""
    t = np.linspace(0, 1, len(points))
    tt = np.linspace(0, 1, n)
    return np.c_[np.interp(tt, t, points[:, 0]), np.interp(tt, t, points[:, 1])]


def make_atlas(geometry: FaceGeometry) -> Atlas:
    """Paint the head's texture maps.

    Parameters
    ----------
    geometry : FaceGeometry
        The head whose neutral landmarks place the features.

    Returns
    -------
    Atlas
    """
    rng = np.random.default_rng(_IDENTITY_SEED)
    w = int(round((_X_RANGE[1] - _X_RANGE[0]) * ATLAS_SCALE))
    h = int(round((_Y_RANGE[1] - _Y_RANGE[0]) * ATLAS_SCALE))
    cols, rows = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    X, Y = cols / ATLAS_SCALE + _X_RANGE[0], rows / ATLAS_SCALE + _Y_RANGE[0]
    lm = geometry.neutral[:68, :2]
    px = Atlas.to_pixels
    shape = (h, w)

    # --- skin: base tone, blotches, pores, cheek redness
    skin = np.empty((h, w, 3), np.float32)
    skin[:] = (0.55, 0.66, 0.85)
    skin *= (1 + 0.035 * _noise(rng, shape, 12))[..., None]
    skin *= (1 + 0.03 * _noise(rng, shape, 0.7))[..., None]
    cheeks = np.exp(-(((np.abs(X) - 0.85) / 0.35) ** 2 + ((Y - 0.6) / 0.35) ** 2))
    skin += cheeks[..., None] * np.array([-0.05, -0.06, 0.02], np.float32)
    # eyelids a little darker, with a crease above each eye
    albedo = skin
    for eye in (range(36, 42), range(42, 48)):
        e = lm[list(eye)]
        lid = _poly_mask(shape, px(np.r_[e[:4], (e[:4] + [0, -0.22])[::-1]]), blur=3)
        albedo *= (1 - 0.1 * lid)[..., None]
        crease = _poly_mask(shape, px(e[:4] + [0, -0.13]), blur=1.2, closed=False, thickness=2)
        albedo *= (1 - 0.25 * crease)[..., None]
        lash = _poly_mask(shape, px(e[[0, 1, 2, 3]] + [0, -0.01]), blur=0.8, closed=False, thickness=3)
        lower = _poly_mask(shape, px(e[[3, 4, 5, 0]] + [0, 0.01]), blur=0.8, closed=False, thickness=1)
        albedo = albedo * (1 - 0.85 * lash)[..., None] * (1 - 0.35 * lower)[..., None]
    # brows: tapered strokes of hair
    strands = 0.75 + 0.25 * _noise(rng, shape, 0.8)
    for brow in (range(17, 22), range(22, 27)):
        b = lm[list(brow)]
        mask = np.zeros(shape, np.float32)
        curve = _smooth_curve(b, 24)
        for k in range(len(curve) - 1):
            frac = k / (len(curve) - 1)
            inner = frac if brow.start == 17 else 1 - frac
            thick = max(1, int(round((0.05 + 0.07 * inner) * ATLAS_SCALE)))
            p0, p1 = (np.round(px(curve[k:k + 2]) * 16).astype(np.int32))
            cv2.line(mask, tuple(p0), tuple(p1), 1.0, thick, cv2.LINE_AA, shift=4)
        mask = cv2.GaussianBlur(mask, (0, 0), 1.2) * strands
        albedo = albedo * (1 - mask[..., None]) + mask[..., None] * np.float32([0.1, 0.13, 0.18])
    # nostrils
    for sx in (-1, 1):
        nos = np.exp(-(((X - sx * 0.16) / 0.06) ** 2 + ((Y - 0.9) / 0.028) ** 2))
        albedo *= (1 - 0.8 * nos)[..., None]
    # lips: the outer lip polygon, darker towards the inner line
    lips = _poly_mask(shape, px(lm[48:60]), blur=1.5)
    inner_line = _poly_mask(shape, px(lm[60:68]), blur=1.5, thickness=2)
    albedo = albedo * (1 - lips[..., None]) + lips[..., None] * np.float32([0.38, 0.36, 0.7])
    albedo *= (1 - 0.35 * inner_line)[..., None]
    # hair: outside the hairline and the temples, inside the head outline
    hairline = geometry.neutral[geometry.groups["hairline"], :2]
    face_poly = np.r_[[[-1.45, 0.3], [-1.42, -0.6]], hairline, [[1.42, -0.6], [1.45, 0.3]],
                      lm[16::-1]]
    face_region = _poly_mask(shape, px(face_poly), blur=4)
    hair = (1 - face_region) * (Y < 0.6)
    strand = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (1, 0), sigmaX=0.6, sigmaY=6)
    hair_col = np.float32([0.09, 0.12, 0.17]) * (1 + 0.35 * strand / strand.std())[..., None]
    albedo = albedo * (1 - hair[..., None]) + hair[..., None] * hair_col

    # --- surface normals of the frontal head
    z = depth(X, Y).astype(np.float32)
    z = cv2.GaussianBlur(z, (0, 0), 1.5)
    dzdx = np.gradient(z, axis=1) * ATLAS_SCALE
    dzdy = np.gradient(z, axis=0) * ATLAS_SCALE
    normals = np.dstack([-dzdx, -dzdy, np.ones_like(z)])
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)

    # --- wrinkles: nasolabial folds and crow's feet (smile), forehead lines (surprise),
    # a vertical furrow between the brows (anger)
    wr = np.zeros((h, w, 3), np.float32)
    for sx in (-1, 1):
        fold = np.array([[0.33, 0.88], [0.5, 1.1], [0.6, 1.35], [0.62, 1.55]]) * [sx, 1]
        wr[..., 0] += 0.45 * _poly_mask(shape, px(_smooth_curve(fold)), blur=2.5, closed=False, thickness=3)
        for dy in (-0.08, 0.0, 0.08):
            foot = np.array([[1.05, dy], [1.22, dy * 1.8]]) * [sx, 1]
            wr[..., 0] += 0.3 * _poly_mask(shape, px(foot), blur=1.0, closed=False, thickness=1)
        furrow = np.array([[0.1, -0.5], [0.08, -0.25]]) * [sx, 1]
        wr[..., 2] += 0.5 * _poly_mask(shape, px(furrow), blur=1.5, closed=False, thickness=2)
    for k, yy in enumerate((-0.82, -0.95, -1.08)):
        xs = np.linspace(-0.8 + 0.1 * k, 0.8 - 0.1 * k, 20)
        line = np.c_[xs, yy + 0.03 * np.sin(xs * 3 + k)]
        wr[..., 1] += 0.35 * _poly_mask(shape, px(line), blur=1.5, closed=False, thickness=2)
    wr = np.clip(wr, 0, 1)

    # --- the hole half: eyeballs and the mouth interior, at the features' own positions
    holes = np.zeros((h, w, 3), np.float32)
    holes[:] = (0.1, 0.08, 0.22)
    mouth_depth = np.exp(-((X / 0.35) ** 2 + ((Y - 1.55) / 0.25) ** 2))
    holes *= (1 - 0.6 * mouth_depth)[..., None]
    tongue = np.exp(-((X / 0.3) ** 2 + ((Y - 1.8) / 0.12) ** 2) ** 2)
    holes = holes * (1 - tongue[..., None]) + tongue[..., None] * np.float32([0.3, 0.32, 0.62])
    teeth = np.zeros(shape, np.float32)
    for top, bottom, width in ((1.33, 1.45, 0.1), (1.62, 1.7, 0.085)):
        for k in range(-3, 4):
            cx = k * width
            tooth = np.array([[cx - width * 0.46, top], [cx + width * 0.46, top],
                              [cx + width * 0.42, bottom], [cx - width * 0.42, bottom]])
            teeth = np.maximum(teeth, _poly_mask(shape, px(tooth), blur=0.8) * (1 - 0.25 * abs(k) / 3))
    holes = holes * (1 - teeth[..., None]) + teeth[..., None] * np.float32([0.82, 0.88, 0.9])
    for eye in (range(36, 42), range(42, 48)):
        c = lm[list(eye)].mean(axis=0)
        r2 = ((X - c[0]) ** 2 + (Y - c[1]) ** 2) / 0.0132  # iris radius 0.115
        corner = np.clip(np.abs(X - c[0]) / 0.3, 0, 1) ** 2   # shadowed towards the corners
        eye_col = np.float32([0.84, 0.87, 0.92]) * (1 - 0.25 * corner)[..., None]
        iris = np.clip(1.5 - r2 * 1.5, 0, 1) ** 0.5
        ang = np.arctan2(Y - c[1], X - c[0])
        iris_col = np.float32([0.18, 0.3, 0.42]) * (1 + 0.25 * np.sin(ang * 17 + r2 * 3))[..., None]
        iris_col *= (1 - 0.5 * np.clip(r2 - 0.7, 0, 1))[..., None]   # darker limbus
        pupil = np.clip((0.16 - r2) * 12, 0, 1)
        glint = np.exp(-(((X - c[0] - 0.035) ** 2 + (Y - c[1] + 0.035) ** 2) / 0.0003))
        ball = eye_col * (1 - iris[..., None]) + iris_col * iris[..., None]
        ball = ball * (1 - pupil[..., None]) + 0.03 * pupil[..., None]
        ball = ball + glint[..., None] * 0.8
        region = np.clip(1.5 - np.hypot((X - c[0]) / 0.4, (Y - c[1]) / 0.25), 0, 1)[..., None]
        holes = holes * (1 - region) + ball * region

    pad = 8
    albedo = np.clip(np.concatenate([albedo, np.zeros((h, pad, 3), np.float32), holes], axis=1), 0, 1)
    flat = np.zeros((h, w + pad, 3), np.float32)
    flat[..., 2] = 1
    normals = np.concatenate([normals, flat], axis=1)
    wr = np.concatenate([wr, np.zeros((h, w + pad, 3), np.float32)], axis=1)
    albedo = cv2.GaussianBlur(albedo, (0, 0), 0.6)  # pre-filter: the frame samples it at ~0.7x
    return Atlas(albedo.astype(np.float32), normals.astype(np.float32), wr.astype(np.float32),
                 float(w + pad))


def make_background(size: tuple[int, int]) -> np.ndarray:
    """A room behind the speaker: a lit wall, a door frame, and the neck and shoulders.

    Parameters
    ----------
    size : (int, int)
        Frame ``(width, height)``.

    Returns
    -------
    (height, width, 3) float32 ndarray
        BGR in [0, 1].
    """
    w, h = size
    rng = np.random.default_rng(_IDENTITY_SEED + 1)
    xx, yy = np.meshgrid(np.linspace(0, 1, w, dtype=np.float32), np.linspace(0, 1, h, dtype=np.float32))
    bg = np.empty((h, w, 3), np.float32)
    bg[:] = (0.62, 0.66, 0.66)
    bg *= (0.75 + 0.35 * (1 - xx) * (1 - 0.4 * yy))[..., None]
    bg *= (1 + 0.02 * _noise(rng, (h, w), 3))[..., None]
    x0, x1 = int(0.06 * w), int(0.22 * w)
    cv2.rectangle(bg, (x0, int(0.08 * h)), (x1, h), (0.35, 0.4, 0.47), -1)
    cv2.rectangle(bg, (x0 + 4, int(0.08 * h) + 4), (x1 - 4, h), (0.42, 0.48, 0.56), -1)
    cv2.rectangle(bg, (int(0.8 * w), int(0.15 * h)), (int(0.95 * w), int(0.4 * h)), (0.55, 0.5, 0.35), -1)
    s = 0.19 * h
    neck = np.array([[w / 2 - 0.75 * s, h * 0.5 + 1.4 * s], [w / 2 + 0.75 * s, h * 0.5 + 1.4 * s],
                     [w / 2 + 0.85 * s, h * 0.5 + 2.6 * s], [w / 2 - 0.85 * s, h * 0.5 + 2.6 * s]])
    cv2.fillConvexPoly(bg, np.round(neck * 16).astype(np.int32), (0.4, 0.5, 0.68), cv2.LINE_AA, shift=4)
    shirt = np.array([[w / 2 - 2.8 * s, h], [w / 2 - 2.2 * s, h * 0.5 + 2.3 * s],
                      [w / 2, h * 0.5 + 2.75 * s], [w / 2 + 2.2 * s, h * 0.5 + 2.3 * s], [w / 2 + 2.8 * s, h]])
    cv2.fillPoly(bg, [np.round(shirt * 16).astype(np.int32)], (0.45, 0.25, 0.2), cv2.LINE_AA, shift=4)
    return cv2.GaussianBlur(bg, (0, 0), 1.0)

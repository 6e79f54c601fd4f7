"""Render synthetic camera videos of a walking person, with their ground truth.

Accuracy tests of the tracker need videos whose truth is known and whose
pixels do not come from the tracker's own body model: this renderer draws
its own person, of a `BodyShape` that tests can make differ from the
tracker's, in a procedurally textured room, with a soft floor shadow, blur
and sensor noise, through `gaitwatch.tracker.camera.Camera` (distortion
included).

Conventions
-----------
- Input points: mapping name -> (T, 3) world metres (z up, floor z = 0) with
  the names of `gaitwatch.tracker.joints.JOINTS`; a frame whose points are
  NaN has nobody in view.
- The person is a set of convex volumes (elliptic frusta around the bones,
  ellipsoids for head and hair, spheres at the joints, a wedge per shoe),
  each sampled by surface points; a volume's silhouette is the convex hull of
  its projected samples, so lens distortion is honoured to the sample
  spacing. Volumes are painted back to front by depth with three-tone
  shading; the true mask is their union.
- Frames are BGR uint8 like OpenCV's, (T, H, W, 3) per camera, the first
  `lead_in_frames` of them showing the empty room.

Pure computation: arrays in, arrays out (`gaitwatch.daemon.scene_files`
writes them to video files for tests).

Recommended use::

    from gaitwatch.synth.normative_walk import simulate_walk
    from gaitwatch.synth.scene import render_scene, BodyShape
    from gaitwatch.synth.scene_setups import side_view
    walk = simulate_walk(5.0, 20.0)
    scene = render_scene(walk.points, [side_view()], rng=np.random.default_rng(0))
    scene.frames[0].shape     # (20 + 100, 480, 640, 3)
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from statistics import NormalDist

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.joints import JOINTS

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]
Colour = tuple[int, int, int]


@dataclass(frozen=True)
class BodyShape:
    """Girths (radii in metres) and clothing colours (BGR) of the rendered person.

    The defaults are an average adult of 1.72 m in long trousers and a
    long-sleeved shirt; `scaled` makes other heights and builds. Frusta are
    elliptic where a ``*_width``/``*_depth`` pair is given (half sizes across
    and along the walking direction).
    """

    hip_width: float = 0.175
    hip_depth: float = 0.115
    waist_width: float = 0.145
    waist_depth: float = 0.105
    chest_width: float = 0.17
    chest_depth: float = 0.115
    shoulder_width: float = 0.15
    shoulder_depth: float = 0.085
    neck: float = 0.05
    head: tuple[float, float, float] = (0.075, 0.095, 0.115)  # across, front-back, up
    thigh: tuple[float, float] = (0.085, 0.055)  # at hip, at knee
    shank: tuple[float, float] = (0.055, 0.04)  # at knee, at ankle
    upper_arm: tuple[float, float] = (0.048, 0.04)
    forearm: tuple[float, float] = (0.038, 0.028)
    hand: float = 0.032
    shoe_width: float = 0.045
    shoe_height: float = 0.075
    shirt: Colour = (150, 85, 45)
    trousers: Colour = (70, 60, 55)
    skin: Colour = (135, 165, 210)
    shoes: Colour = (35, 32, 30)
    hair: Colour = (40, 50, 65)

    def scaled(
        self, height_m: float = 1.72, *, limbs: float = 1.0, torso: float = 1.0
    ) -> BodyShape:
        """This shape for another height, limb and torso girths multiplied by `limbs`, `torso`."""
        k = height_m / 1.72
        t, g = k * torso, k * limbs
        return replace(
            self,
            hip_width=self.hip_width * t,
            hip_depth=self.hip_depth * t,
            waist_width=self.waist_width * t,
            waist_depth=self.waist_depth * t,
            chest_width=self.chest_width * t,
            chest_depth=self.chest_depth * t,
            shoulder_width=self.shoulder_width * t,
            shoulder_depth=self.shoulder_depth * t,
            neck=self.neck * g,
            head=tuple(r * k for r in self.head),  # type: ignore[arg-type]
            thigh=tuple(r * g for r in self.thigh),  # type: ignore[arg-type]
            shank=tuple(r * g for r in self.shank),  # type: ignore[arg-type]
            upper_arm=tuple(r * g for r in self.upper_arm),  # type: ignore[arg-type]
            forearm=tuple(r * g for r in self.forearm),  # type: ignore[arg-type]
            hand=self.hand * k,
            shoe_width=self.shoe_width * k,
            shoe_height=self.shoe_height * k,
        )

    @classmethod
    def heavy(cls, height_m: float = 1.72) -> BodyShape:
        """A broad build in other clothes: a body shape unlike the tracker's model."""
        return replace(
            cls(),
            shirt=(60, 60, 160),
            trousers=(110, 80, 40),
            skin=(110, 140, 190),
            hair=(150, 150, 150),
        ).scaled(height_m, limbs=1.2, torso=1.3)

    @classmethod
    def thin(cls, height_m: float = 1.72) -> BodyShape:
        """A slight build in light clothes, thinner than the tracker's thinnest build."""
        return replace(
            cls(), shirt=(190, 190, 180), trousers=(150, 120, 90), hair=(200, 200, 200)
        ).scaled(height_m, limbs=0.82, torso=0.8)


@dataclass(frozen=True)
class Box:
    """A piece of furniture: an axis-aligned box on the floor."""

    center_xy: tuple[float, float]
    size: tuple[float, float, float]  # x, y, z extents in metres
    colour: Colour


@dataclass(frozen=True)
class Room:
    """A rectangular room, x0 <= x <= x1, y0 <= y <= y1, 0 <= z <= height (metres).

    Every camera must stand inside it. Furniture should stand away from the
    walkway so that it never hides the person (the true mask ignores it).
    """

    x: tuple[float, float] = (-4.8, 4.8)
    y: tuple[float, float] = (-5.0, 2.4)
    height: float = 2.6
    furniture: tuple[Box, ...] = (
        Box((-2.6, 2.15), (1.2, 0.45, 0.85), (60, 90, 120)),
        Box((1.9, 2.1), (0.9, 0.55, 1.9), (40, 70, 100)),
        Box((3.9, 1.4), (1.6, 0.8, 0.45), (110, 100, 140)),
        Box((-4.3, 0.8), (0.8, 0.8, 0.75), (90, 110, 100)),
    )


@dataclass
class Scene:
    """A rendered scene.

    Attributes
    ----------
    cameras : list[Camera]
        The true cameras the frames were rendered with.
    frames : list of (T, H, W, 3) uint8
        BGR video frames per camera.
    masks : list of (T, H, W) bool
        True foreground (the person, not the shadow) per camera.
    backgrounds : list of (H, W, 3) uint8
        The clean empty room per camera (no noise, no blur).
    points : dict[str, (T, 3) ndarray]
        Ground-truth points per video frame, NaN where nobody is there.
    lead_in_frames : int
        Empty-room frames at the start.
    body : BodyShape
    """

    cameras: list[Camera]
    frames: list[NDArray[np.uint8]]
    masks: list[NDArray[np.bool_]]
    backgrounds: list[NDArray[np.uint8]]
    points: dict[str, Array]
    lead_in_frames: int
    body: BodyShape = field(default_factory=BodyShape)

    @property
    def n_frames(self) -> int:
        return int(self.frames[0].shape[0])


# ---------------------------------------------------------------- geometry


def _unit(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _perp(axis: Array, ref: Array) -> tuple[Array, Array]:
    """Unit vectors u, w (T, 3) perpendicular to unit `axis`, u as close to `ref` as possible."""
    u = ref - np.sum(ref * axis, axis=-1, keepdims=True) * axis
    bad = np.linalg.norm(u, axis=-1) < 1e-6
    if np.any(bad):
        alt = np.where(np.abs(axis[..., :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        u2 = alt - np.sum(alt * axis, axis=-1, keepdims=True) * axis
        u = np.where(bad[..., None], u2, u)
    u = _unit(u)
    return u, np.cross(axis, u)


_RING = np.linspace(0, 2 * np.pi, 16, endpoint=False)
_COS, _SIN = np.cos(_RING), np.sin(_RING)


def _frustum(
    a: Array, b: Array, ra: tuple[float, float], rb: tuple[float, float], ref: Array
) -> Array:
    """Samples (T, 32, 3) of an elliptic frustum from a to b (T, 3); radii (across, x axis)."""
    axis = _unit(b - a)
    u, w = _perp(axis, ref)
    rings = []
    for c, (r1, r2) in ((a, ra), (b, rb)):
        rings.append(
            c[:, None, :]
            + r1 * _COS[None, :, None] * u[:, None, :]
            + r2 * _SIN[None, :, None] * w[:, None, :]
        )
    return np.concatenate(rings, axis=1)


def _fibonacci(n: int) -> Array:
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)


_SPHERE = _fibonacci(48)


def _ellipsoid(c: Array, radii: tuple[float, float, float], lat: Array, fwd: Array) -> Array:
    """Samples (T, 48, 3) of an ellipsoid at c with radii along lat, fwd and up (z)."""
    up = np.array([0.0, 0.0, 1.0])
    s = _SPHERE * np.array(radii)
    return (
        c[:, None, :]
        + s[None, :, 0:1] * lat[:, None, :]
        + s[None, :, 1:2] * fwd[:, None, :]
        + s[None, :, 2:3] * up
    )


@dataclass
class _Part:
    samples: Array  # (T, K, 3)
    colour: Colour
    order_bias: float = 0.0  # added to depth: negative = drawn later (in front)


def _body_parts(p: Mapping[str, Array], body: BodyShape) -> list[_Part]:
    """The person's volumes as surface samples, for every frame."""
    up = np.array([0.0, 0.0, 1.0])
    lat = _unit(p["l_hip"] - p["r_hip"])
    fwd = _unit(np.cross(lat, up))
    sh_lat = _unit(p["l_shoulder"] - p["r_shoulder"])
    trunk = p["neck"] - p["sacrum"]
    tdir = _unit(trunk)
    hips_c = p["sacrum"] - 0.05 * tdir
    waist_c = p["sacrum"] + 0.45 * trunk
    chest_c = p["sacrum"] + 0.82 * trunk
    sh_c = 0.5 * (p["l_shoulder"] + p["r_shoulder"])
    parts = [
        _Part(
            _frustum(
                hips_c,
                waist_c,
                (body.hip_width, body.hip_depth),
                (body.waist_width, body.waist_depth),
                lat,
            ),
            body.trousers,
        ),
        _Part(
            _frustum(
                waist_c,
                chest_c,
                (body.waist_width * 1.02, body.waist_depth * 1.02),
                (body.chest_width, body.chest_depth),
                sh_lat,
            ),
            body.shirt,
        ),
        _Part(
            _frustum(
                chest_c,
                sh_c + 0.01 * tdir,
                (body.chest_width, body.chest_depth),
                (body.shoulder_width, body.shoulder_depth),
                sh_lat,
            ),
            body.shirt,
        ),
    ]
    head = p["head"]
    hdir = _unit(head - p["neck"])
    parts.append(
        _Part(
            _frustum(
                p["neck"] - 0.02 * hdir, head, (body.neck, body.neck), (body.neck, body.neck), lat
            ),
            body.skin,
        )
    )
    parts.append(_Part(_ellipsoid(head, body.head, lat, fwd), body.skin))
    hr = body.head
    hair_c = head + 0.25 * hr[2] * up - 0.2 * hr[1] * fwd
    parts.append(
        _Part(_ellipsoid(hair_c, (hr[0] * 1.06, hr[1] * 0.98, hr[2] * 0.85), lat, fwd), body.hair)
    )
    for s in "lr":
        hip, knee, ankle = p[f"{s}_hip"], p[f"{s}_knee"], p[f"{s}_ankle"]
        shoulder, elbow, wrist = p[f"{s}_shoulder"], p[f"{s}_elbow"], p[f"{s}_wrist"]
        heel, toe = p[f"{s}_heel"], p[f"{s}_toe"]
        parts.append(
            _Part(
                _frustum(hip, knee, (body.thigh[0],) * 2, (body.thigh[1],) * 2, lat), body.trousers
            )
        )
        parts.append(_Part(_ellipsoid(knee, (body.thigh[1],) * 3, lat, fwd), body.trousers))
        parts.append(
            _Part(
                _frustum(knee, ankle, (body.shank[0],) * 2, (body.shank[1],) * 2, lat),
                body.trousers,
            )
        )
        parts.append(
            _Part(
                _frustum(shoulder, elbow, (body.upper_arm[0],) * 2, (body.upper_arm[1],) * 2, fwd),
                body.shirt,
            )
        )
        parts.append(
            _Part(_ellipsoid(shoulder, (body.upper_arm[0] * 1.1,) * 3, lat, fwd), body.shirt)
        )
        parts.append(_Part(_ellipsoid(elbow, (body.upper_arm[1],) * 3, lat, fwd), body.shirt))
        parts.append(
            _Part(
                _frustum(elbow, wrist, (body.forearm[0],) * 2, (body.forearm[1],) * 2, fwd),
                body.shirt,
            )
        )
        fdir = _unit(wrist - elbow)
        parts.append(
            _Part(
                _frustum(
                    wrist - 0.01 * fdir,
                    wrist + 2.6 * body.hand * fdir,
                    (body.hand, body.hand * 0.6),
                    (body.hand * 0.8, body.hand * 0.45),
                    fwd,
                ),
                body.skin,
            )
        )
        # shoe: a wedge from heel to toe under the ankle, its sole at the heel and
        # toe points, which stand on the floor in stance (it was drawn 1 cm lower,
        # into the floor: the silhouette then reached a centimetre below the floor
        # line, which a model standing on the floor matched side-on by coming
        # some 5 cm nearer the camera)
        along = _unit(toe - heel)
        side = _unit(np.cross(along, up))
        sup = np.cross(side, along)
        w, h = body.shoe_width, body.shoe_height
        pts = []
        for base, ww, hh in ((heel, w * 0.85, h), (toe, w * 0.8, 0.45 * h)):
            for dz in (0.0, hh):
                for dy in (-ww, ww):
                    pts.append(base + dy * side + dz * sup)
        for k in range(8):
            a = 2 * np.pi * k / 8
            pts.append(ankle + 0.04 * (np.cos(a) * side + np.sin(a) * along) + 0.02 * sup)
        parts.append(_Part(np.stack(pts, axis=1), body.shoes))
    return parts


# ---------------------------------------------------------------- the room


def _value_noise(
    rng: np.random.Generator, shape: tuple[int, int], cell: float
) -> NDArray[np.float32]:
    """Smooth noise in [-1, 1] of the given shape, features about `cell` pixels wide."""
    small = (max(2, int(shape[1] / cell) + 2), max(2, int(shape[0] / cell) + 2))
    base = rng.uniform(-1, 1, size=(small[1], small[0])).astype(np.float32)
    return cv2.resize(base, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC).clip(-1, 1)


_TEX = 0.01  # texture resolution, metres per texel


def _floor_texture(rng: np.random.Generator, room: Room) -> NDArray[np.float32]:
    """Wooden planks along x, (Ny, Nx, 3) float BGR 0..255."""
    nx = int((room.x[1] - room.x[0]) / _TEX) + 2
    ny = int((room.y[1] - room.y[0]) / _TEX) + 2
    x = np.arange(nx) * _TEX
    y = np.arange(ny) * _TEX
    plank_w = 0.14
    row = (y // plank_w).astype(int)
    n_rows = row.max() + 1
    offsets = rng.uniform(0, 1.4, n_rows)
    lengths = rng.uniform(1.0, 1.6, n_rows)
    X = x[None, :] + offsets[row][:, None]
    col = np.floor(X / lengths[row][:, None]).astype(int)
    plank_id = (row[:, None] * 97 + col * 31) % 1009
    tone = rng.uniform(0.8, 1.15, 1009).astype(np.float32)[plank_id]
    base = np.array(rng.choice([(70, 115, 160), (95, 140, 180), (55, 85, 120)]), np.float32)
    grain = 0.06 * _value_noise(rng, (ny, nx), 6) + 0.04 * np.sin(
        X / 0.013 + 3 * _value_noise(rng, (ny, nx), 40)
    )
    tex = base[None, None, :] * (tone * (1 + grain))[..., None]
    gap_y = (y % plank_w) < 0.006
    gap_x = (X % lengths[row][:, None]) < 0.006
    tex[gap_y[:, None] | gap_x] *= 0.55
    return tex


def _wall_texture(
    rng: np.random.Generator, length: float, room: Room, paint: NDArray[np.float32], decorate: bool
) -> NDArray[np.float32]:
    """A painted wall, (Nz, Nl, 3) float BGR; row 0 at the floor."""
    nl = int(length / _TEX) + 2
    nz = int(room.height / _TEX) + 2
    tex = paint[None, None, :] * (1 + 0.03 * _value_noise(rng, (nz, nl), 60))[..., None]
    tex *= (1 + 0.015 * _value_noise(rng, (nz, nl), 3))[..., None]
    tex[: int(0.1 / _TEX)] = (225, 228, 230)  # skirting board
    tex[int(0.1 / _TEX) : int(0.11 / _TEX)] *= 0.7
    if decorate:
        # a door, a picture and a window at random places along the wall
        slots = rng.permutation(np.linspace(0.8, length - 1.2, 4))[:3]
        door, pic, win = (int(s / _TEX) for s in slots)
        tex[: int(2.05 / _TEX), door : door + int(0.9 / _TEX)] = (50, 80, 115)
        tex[: int(2.05 / _TEX), door + int(0.04 / _TEX) : door + int(0.86 / _TEX)] *= 1.25
        z0, z1 = int(1.35 / _TEX), int(1.8 / _TEX)
        tex[z0:z1, pic : pic + int(0.6 / _TEX)] = (30, 30, 30)
        art = rng.uniform(40, 230, size=(3, 4, 3)).astype(np.float32)
        inner = cv2.resize(
            art, (int(0.54 / _TEX), int(0.39 / _TEX)), interpolation=cv2.INTER_NEAREST
        )
        tex[z0 + 3 : z0 + 3 + inner.shape[0], pic + 3 : pic + 3 + inner.shape[1]] = inner
        z0, z1 = int(0.95 / _TEX), int(2.05 / _TEX)
        tex[z0:z1, win : win + int(1.0 / _TEX)] = (245, 240, 235)
        tex[z0 + 4 : z1 - 4, win + 4 : win + int(0.5 / _TEX) - 2] = (250, 235, 215)
        tex[z0 + 4 : z1 - 4, win + int(0.5 / _TEX) + 2 : win + int(1.0 / _TEX) - 4] = (
            250,
            235,
            215,
        )
    return tex


def render_background(
    camera: Camera,
    room: Room,
    rng: np.random.Generator,
    *,
    textures: dict[str, NDArray[np.float32]] | None = None,
) -> NDArray[np.uint8]:
    """The empty room seen by `camera`, (H, W, 3) uint8 BGR, by casting a ray per pixel."""
    c = camera.center
    if not (
        room.x[0] < c[0] < room.x[1] and room.y[0] < c[1] < room.y[1] and 0 < c[2] < room.height
    ):
        raise ValueError(
            f"camera {camera.name!r} at {np.round(c, 2).tolist()} is outside the room; "
            "make the Room larger or move the camera"
        )
    if textures is None:
        textures = room_textures(room, rng)
    w, h = camera.size
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    _, d = camera.pixel_ray(np.stack([uu, vv], axis=-1))
    d = d.reshape(-1, 3)
    lo = np.array([room.x[0], room.y[0], 0.0])
    hi = np.array([room.x[1], room.y[1], room.height])
    with np.errstate(divide="ignore", invalid="ignore"):
        t_hi = (hi - c) / d
        t_lo = (lo - c) / d
    t_exit = np.where(d > 0, t_hi, np.where(d < 0, t_lo, np.inf))
    axis = np.argmin(t_exit, axis=1)
    t = t_exit[np.arange(d.shape[0]), axis]
    P = c + t[:, None] * d
    out = np.zeros((d.shape[0], 3), np.float32)
    which = axis * 2 + (d[np.arange(d.shape[0]), axis] > 0)  # 0:x0 1:x1 2:y0 3:y1 4:floor 5:ceiling

    def sample(tex: NDArray[np.float32], s: Array, r: Array, m: NDArray[np.bool_]) -> None:
        n = int(m.sum())
        if n == 0:
            return
        cols = 1024  # remap wants maps under 32767 per side
        rows = -(-n // cols)
        mx = np.zeros(rows * cols, np.float32)
        my = np.zeros(rows * cols, np.float32)
        mx[:n] = s[m] / _TEX
        my[:n] = r[m] / _TEX
        got = cv2.remap(
            tex,
            mx.reshape(rows, cols),
            my.reshape(rows, cols),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REFLECT,
        )
        out[m] = got.reshape(-1, 3)[:n]

    sample(textures["floor"], P[:, 0] - room.x[0], P[:, 1] - room.y[0], which == 4)
    out[which == 5] = (215, 220, 222)
    sample(textures["y1"], P[:, 0] - room.x[0], P[:, 2], which == 3)
    sample(textures["y0"], room.x[1] - P[:, 0], P[:, 2], which == 2)
    sample(textures["x0"], room.y[1] - P[:, 1], P[:, 2], which == 0)
    sample(textures["x1"], P[:, 1] - room.y[0], P[:, 2], which == 1)
    # a ceiling light over the room centre; the floor far away gets darker
    centre = np.array([(room.x[0] + room.x[1]) / 2, (room.y[0] + room.y[1]) / 2, room.height])
    dist2 = np.sum((P - centre) ** 2, axis=1)
    light = 0.72 + 0.4 * np.exp(-dist2 / (2 * 3.0**2))
    img = (out * light[:, None].astype(np.float32)).reshape(h, w, 3)
    for box in sorted(
        room.furniture, key=lambda b: -camera.depth(np.array([*b.center_xy, b.size[2] / 2]))
    ):
        _draw_box(img, camera, box)
    r2 = ((uu - w / 2) ** 2 + (vv - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
    img *= (1 - 0.22 * r2)[..., None].astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def room_textures(room: Room, rng: np.random.Generator) -> dict[str, NDArray[np.float32]]:
    """The room's surface textures, drawn once per scene so that every camera sees the same room."""
    paints = [
        np.array(c, np.float32)
        for c in rng.permutation(
            [(200, 210, 215), (175, 195, 205), (195, 200, 185), (210, 205, 200)]
        )
    ]
    lx, ly = room.x[1] - room.x[0], room.y[1] - room.y[0]
    return {
        "floor": _floor_texture(rng, room),
        "y1": _wall_texture(rng, lx, room, paints[0], True),
        "y0": _wall_texture(rng, lx, room, paints[1], True),
        "x0": _wall_texture(rng, ly, room, paints[2], True),
        "x1": _wall_texture(rng, ly, room, paints[3], False),
    }


def _draw_box(img: NDArray[np.float32], camera: Camera, box: Box) -> None:
    cx, cy = box.center_xy
    sx, sy, sz = box.size
    corners = np.array(
        [
            [cx + i * sx / 2, cy + j * sy / 2, k * sz]
            for k in (0, 1)
            for j in (-1, 1)
            for i in (-1, 1)
        ]
    )
    if np.any(camera.depth(corners) <= 0.05):
        return
    faces = [  # corner indices, outward normal, shade
        ((4, 5, 7, 6), (0, 0, 1), 1.1),
        ((0, 1, 5, 4), (0, -1, 0), 0.95),
        ((2, 3, 7, 6), (0, 1, 0), 0.95),
        ((0, 2, 6, 4), (-1, 0, 0), 0.8),
        ((1, 3, 7, 5), (1, 0, 0), 0.8),
    ]
    uv = camera.project(corners)
    c = camera.center
    col = np.array(box.colour, np.float32)
    for idx, normal, shade in faces:
        fc = corners[list(idx)].mean(axis=0)
        if np.dot(np.array(normal), c - fc) <= 0:
            continue
        poly = np.round(uv[list(idx)] * 16).astype(np.int32)
        cv2.fillConvexPoly(img, poly, tuple(float(v) for v in col * shade), cv2.LINE_AA, shift=4)


# ---------------------------------------------------------------- the scene


def render_scene(
    points: Mapping[str, NDArray[np.floating]],
    cameras: Sequence[Camera],
    *,
    rng: np.random.Generator,
    body: BodyShape | None = None,
    background: Room | Sequence[NDArray[np.uint8]] | None = None,
    noise_sigma: float = 3.0,
    blur_sigma: float = 0.7,
    shadow: bool = True,
    shadow_strength: float = 0.4,
    gain_jitter: float = 0.005,
    lead_in_frames: int = 20,
    light_dir: tuple[float, float, float] = (0.35, 0.25, -1.0),
) -> Scene:
    """Render `points` through `cameras` into noisy video frames with their true masks.

    Parameters
    ----------
    points : mapping name -> (T, 3) ndarray
        The 19 points of `JOINTS` in world metres; NaN frames are empty.
    cameras : list of Camera
        The true cameras (a calibration error is added by the caller to what
        it tells the tracker, see `scene_setups.perturb`).
    rng : numpy Generator
        Draws the room's textures and colours, the noise and the flicker.
    body : BodyShape, optional
        Girths and colours; default `BodyShape().scaled(height)` with the
        height read off the points.
    background : Room or list of (H, W, 3) uint8, optional
        A room to render (default `Room()`), or ready images per camera.
    noise_sigma : float
        Standard deviation of the Gaussian sensor noise, grey levels.
    blur_sigma : float
        Gaussian blur of the optics, pixels (0: none).
    shadow : bool
        Draw a soft shadow on the floor, cast along `light_dir`.
    shadow_strength : float
        Fraction of the light the shadow takes away at its core.
    gain_jitter : float
        Relative frame-to-frame brightness flicker (auto exposure).
    lead_in_frames : int
        Frames of empty room before the first frame of `points`.

    Returns
    -------
    Scene
    """
    missing = [n for n in JOINTS if n not in points]
    if missing:
        raise ValueError(
            f"render_scene: points lack {missing}; give all of gaitwatch.tracker.joints.JOINTS"
        )
    P = {n: np.asarray(points[n], np.float64) for n in JOINTS}
    T = P["sacrum"].shape[0]
    if any(p.shape != (T, 3) for p in P.values()):
        raise ValueError("render_scene: every point needs the same (T, 3) shape")
    if not cameras:
        raise ValueError("render_scene: give at least one camera")
    present = np.all(np.stack([np.all(np.isfinite(p), axis=1) for p in P.values()]), axis=0)
    if body is None:
        feet = np.minimum(P["l_heel"][:, 2], P["r_heel"][:, 2])
        top = P["head"][:, 2] - feet
        height = float(np.nanmedian(top[present]) / 0.87) if present.any() else 1.72
        body = BodyShape().scaled(float(np.clip(height, 1.0, 2.2)))
    safe = {n: np.where(present[:, None], p, 0.0) for n, p in P.items()}
    parts = _body_parts(safe, body)
    light = _unit(np.asarray(light_dir, np.float64))

    if isinstance(background, Room) or background is None:
        room = background if isinstance(background, Room) else Room()
        tex = room_textures(room, rng)
        backgrounds = [render_background(cam, room, rng, textures=tex) for cam in cameras]
    else:
        backgrounds = [np.asarray(b, np.uint8) for b in background]
        if len(backgrounds) != len(cameras):
            raise ValueError(
                f"render_scene: {len(backgrounds)} background images for {len(cameras)} cameras"
            )
        for b, cam in zip(backgrounds, cameras, strict=True):
            if b.shape != (cam.size[1], cam.size[0], 3):
                raise ValueError(
                    f"render_scene: background of {b.shape} does not fit camera {cam.name!r} "
                    f"of size {cam.size}; give (H, W, 3) images"
                )

    n_total = lead_in_frames + T
    frames_out, masks_out = [], []
    for cam, bg in zip(cameras, backgrounds, strict=True):
        w, h = cam.size
        frames = np.empty((n_total, h, w, 3), np.uint8)
        masks_u8 = np.zeros((n_total, h, w), np.uint8)
        # all samples of all parts, projected at once
        uv = [cam.project(pt.samples) for pt in parts]  # each (T, K, 2)
        depth = np.stack(
            [cam.depth(pt.samples.mean(axis=1)) for pt in parts], axis=1
        )  # (T, n_parts)
        # hair in front of the head unless the camera sees the face
        view = _unit(safe["head"] - cam.center)
        fwd = _unit(np.cross(_unit(safe["l_hip"] - safe["r_hip"]), [0.0, 0.0, 1.0]))
        sees_face = np.sum(view * fwd, axis=1) < -0.5
        depth[:, 5] = np.where(sees_face, depth[:, 4] + 0.01, depth[:, 4] - 0.01)
        if shadow:
            shadow_uv = []
            for pt in parts:
                s = pt.samples
                k = -s[..., 2:3] / light[2]
                shadow_uv.append(cam.project(s + k * light))
        bgf = bg.astype(np.float32)
        sigma_shadow = 2.5 + 0.012 * w
        for i in range(n_total):
            j = i - lead_in_frames
            img = bgf.copy()
            mask = masks_u8[i]
            if j >= 0 and present[j]:
                if shadow:
                    _cast_shadow(img, [suv[j] for suv in shadow_uv], sigma_shadow, shadow_strength)
                for k in np.argsort(-depth[j]):
                    _paint_part(img, mask, uv[k][j], parts[k].colour)
            if blur_sigma > 0:
                img = np.asarray(cv2.GaussianBlur(img, (0, 0), blur_sigma), np.float32)
            gain = 1.0 + gain_jitter * rng.standard_normal()
            noise = cv2.LUT(rng.integers(0, 256, img.shape, dtype=np.uint8), _GAUSS_LUT)
            # frame = gain * image + sigma * noise, saturated to uint8
            frames[i] = cv2.addWeighted(img, gain, noise, noise_sigma, 0.0, dtype=cv2.CV_8U)
        masks = masks_u8.view(bool)
        frames_out.append(frames)
        masks_out.append(masks)

    gt = {
        n: np.concatenate(
            [np.full((lead_in_frames, 3), np.nan), np.where(present[:, None], p, np.nan)]
        )
        for n, p in P.items()
    }
    return Scene(
        cameras=list(cameras),
        frames=frames_out,
        masks=masks_out,
        backgrounds=backgrounds,
        points=gt,
        lead_in_frames=lead_in_frames,
        body=body,
    )


def _hull(uv: Array) -> NDArray[np.int32] | None:
    if not np.all(np.isfinite(uv)):
        return None
    pts = np.round(uv * 16).astype(np.int32)
    if np.abs(pts).max() > 2**24:
        return None
    return np.asarray(cv2.convexHull(pts), np.int32)


# unit Gaussian noise from random bytes by its inverse CDF at 256 quantiles: six times faster
# than drawing normals, and the same distribution up to 2.9 sigma
_GAUSS_LUT = np.array([NormalDist().inv_cdf((k + 0.5) / 256) for k in range(256)], np.float32)
_GAUSS_LUT /= _GAUSS_LUT.std()


def _cast_shadow(
    img: NDArray[np.float32], polys: list[Array], sigma: float, strength: float
) -> None:
    """Darken img under the floor shadow polygons, blurred by sigma, inside their bounding box."""
    h, w = img.shape[:2]
    finite = [p for p in polys if np.all(np.isfinite(p))]
    if not finite:
        return
    allp = np.concatenate(finite)
    pad = int(3 * sigma) + 2
    x0, y0 = np.floor(allp.min(axis=0)).astype(int) - pad
    x1, y1 = np.ceil(allp.max(axis=0)).astype(int) + pad
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if x1 <= x0 or y1 <= y0:
        return
    sm = np.zeros((y1 - y0, x1 - x0), np.float32)
    for p in finite:
        _fill_hull(sm, p - [x0, y0], 1.0)
    sm = cv2.GaussianBlur(sm, (0, 0), sigma)
    img[y0:y1, x0:x1] *= (1 - strength * sm)[..., None]


def _fill_hull(img: NDArray[np.float32], uv: Array, value: float) -> None:
    hull = _hull(uv)
    if hull is not None:
        cv2.fillConvexPoly(img, hull, value, cv2.LINE_8, shift=4)


_LIGHT_2D = np.array([-0.45, -0.9])  # highlights towards the upper left of each part


def _paint_part(
    img: NDArray[np.float32], mask: NDArray[np.uint8], uv: Array, colour: Colour
) -> None:
    """Fill one volume's silhouette with three-tone shading, and mark it in the mask."""
    hull = _hull(uv)
    if hull is None:
        return
    col = np.array(colour, np.float32)
    cv2.fillConvexPoly(mask, hull, 1, cv2.LINE_8, shift=4)
    cv2.fillConvexPoly(img, hull, tuple(float(v) for v in col * 0.72), cv2.LINE_AA, shift=4)
    pts = hull.reshape(-1, 2).astype(np.float64)
    centre = pts.mean(axis=0)
    extent = np.ptp(pts, axis=0).min()
    for scale, shade in ((0.72, 0.95), (0.38, 1.12)):
        inner = centre + scale * (pts - centre) + (1 - scale) * 0.35 * extent * _LIGHT_2D
        cv2.fillConvexPoly(
            img,
            np.round(inner).astype(np.int32),
            tuple(float(v) for v in np.clip(col * shade, 0, 255)),
            cv2.LINE_AA,
            shift=4,
        )

"""The room around the virtual studio and the body's shadow on its floor (for synth.shade).

A box room centred on the capture volume: a wooden floor at z = 0 (planks of
varying tone with grain and dark joints), walls of tinted panels with blotches
and a skirting board, a plain ceiling. The textures are functions of the world
position, so all cameras see the same room, with a fixed colour grain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..config import ShadeParams
from ..core import Camera, Mesh
from ..studio import pixel_rays
from .render import triangle_pixels

FLOOR = np.array([128.0, 131.0, 138.0])  # grey laminate: a wooden floor is the hue of skin, and studios avoid it
WALL = np.array([150.0, 184.0, 172.0])  # sage green-grey
CEILING = np.array([200.0, 200.0, 196.0])
PLANK = 0.18  # metres wide
PANEL = 1.2  # metres wide
SKIRTING = 0.12  # metres high
_SHADOW_CELL = 0.02  # metres per cell of the floor shadow map


def backdrop(camera: Camera, centre: np.ndarray, params: ShadeParams, index: int):
    """The lit empty room seen by ``camera`` (a :class:`synth.shade.Backdrop`); ``index`` seeds its gain."""
    from .shade import Backdrop, downsample, light_direction

    origin, d = camera.centre, pixel_rays(camera)
    hit, surface = _room_hits(origin, d, centre, params)
    light = light_direction(params)
    ambient = np.zeros(d.shape)
    key = np.zeros(d.shape)
    rng = np.random.default_rng([params.seed, 99])
    for name, where in surface.items():
        albedo = _texture(name, hit[where], centre, rng)
        if name == "floor":
            key[where] = albedo * params.key * light[2]
            ambient[where] = albedo * params.ambient
        else:
            normal = _wall_normal(name)
            ambient[where] = albedo * (params.ambient + params.key * max(0.0, float(normal @ light)))
    floor_xy = np.full(d.shape[:2] + (2,), np.nan)
    floor_xy[surface["floor"]] = hit[surface["floor"]][:, :2]
    gain = 1.0 + params.gain_jitter * np.random.default_rng([params.seed, 7, index]).uniform(-1.0, 1.0, 3)
    s = params.supersample
    return Backdrop(camera, downsample(ambient + key, s), ambient, key, floor_xy, gain)


def _room_hits(origin: np.ndarray, d: np.ndarray, centre: np.ndarray, params: ShadeParams):
    """World points where the rays ``d`` (H, W, 3) from ``origin`` meet the room, and which surface each is on."""
    big = np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = {
            "floor": np.where(d[..., 2] < 0, -origin[2] / d[..., 2], big),
            "ceiling": np.where(d[..., 2] > 0, (params.ceiling - origin[2]) / d[..., 2], big),
        }
        for axis, name in ((0, "x"), (1, "y")):
            for sign in (-1, 1):
                wall = centre[axis] + sign * params.room_half_size
                t = (wall - origin[axis]) / d[..., axis]
                ts[f"wall{'+' if sign > 0 else '-'}{name}"] = np.where(t > 0, t, big)
    names = list(ts)
    stack = np.stack([ts[n] for n in names])
    which = np.argmin(stack, axis=0)
    hit = origin + np.min(stack, axis=0)[..., None] * d
    return hit, {n: which == k for k, n in enumerate(names)}


def _wall_normal(name: str) -> np.ndarray:
    if name == "ceiling":
        return np.array([0.0, 0.0, -1.0])
    axis = 0 if name.endswith("x") else 1
    n = np.zeros(3)
    n[axis] = -1.0 if "+" in name else 1.0  # pointing into the room
    return n


def _texture(name: str, p: np.ndarray, centre: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) albedo of the room surface ``name`` at world points ``p`` (N, 3)."""
    grain = _grain(p, rng)
    if name == "ceiling":
        return CEILING * (1.0 + 0.02 * grain)
    if name == "floor":
        x, y = p[:, 0] - centre[0], p[:, 1] - centre[1]
        plank = np.floor(y / PLANK)
        tone = 0.9 + 0.2 * _hash(plank)  # each plank its own shade
        streak = 0.08 * _noise(x / 0.6, y / 0.01 + 17.0 * plank, rng)
        side = np.abs(y / PLANK - np.round(y / PLANK)) * PLANK
        joint = (side < 0.003) | ((x + 0.77 * plank) % 2.4 < 0.006)  # long joints, staggered plank ends
        dark = np.where(joint, 0.7, 1.0)
        colour = FLOOR * (tone + streak)[:, None] * dark[:, None]
        return colour * (1.0 + 0.03 * grain)
    along = p[:, 1] if name.endswith("x") else p[:, 0]
    panel = np.floor(along / PANEL)
    tint = np.stack([1 + 0.08 * _hash(panel + 3), 1 + 0.06 * _hash(panel + 5), 1 + 0.08 * _hash(panel + 7)], axis=1)
    blotch = 1.0 + 0.12 * _noise(along / 0.35, p[:, 2] / 0.35, rng)
    colour = WALL * tint * blotch[:, None]
    colour[p[:, 2] < SKIRTING] = [235.0, 232.0, 225.0]  # white skirting board
    return colour * (1.0 + 0.03 * grain)


def _grain(p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) fixed colour grain in [-1, 1] per 5 mm cell of the world (the surfaces' fine texture)."""
    cell = np.floor(p / 0.005).astype(np.int64)
    key = (cell[:, 0] * 73856093) ^ (cell[:, 1] * 19349663) ^ (cell[:, 2] * 83492791)
    return np.stack([_hash(key + c) for c in range(3)], axis=1)


def _hash(k: np.ndarray) -> np.ndarray:
    """A repeatable pseudo-random value in [-1, 1] per integer ``k`` (any shape)."""
    k = np.asarray(k).astype(np.int64).astype(np.uint64)
    k = (k ^ (k >> np.uint64(16))) * np.uint64(0x45D9F3B) & np.uint64(0xFFFFFFFF)
    k = (k ^ (k >> np.uint64(16))) * np.uint64(0x45D9F3B) & np.uint64(0xFFFFFFFF)
    k = k ^ (k >> np.uint64(16))
    return (k % np.uint64(20001)).astype(float) / 10000.0 - 1.0


def _noise(u: np.ndarray, v: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Smooth value noise in about [-1, 1] at lattice coordinates (u, v): two octaves."""
    lattice = rng.uniform(-1.0, 1.0, (2, 128, 128))
    out = np.zeros(len(u))
    for octave, amp in ((0, 0.7), (1, 0.3)):
        s = 2.0**octave
        out += amp * ndimage.map_coordinates(lattice[octave], [u * s, v * s], order=1, mode="grid-wrap")
    return out


@dataclass(frozen=True, eq=False)
class FloorShadow:
    """The body's soft shadow on the floor z = 0: strength in [0, 1] on a grid of ``_SHADOW_CELL`` cells."""

    soft: np.ndarray  # (NY, NX) strength (1 = all of the key light blocked, before shadow_opacity)
    lo: np.ndarray  # (2,) world x, y of cell [0, 0]'s centre

    def strength(self, xy: np.ndarray) -> np.ndarray:
        """(...) strength at world floor points ``xy`` (..., 2); NaN (not floor) and points off the grid get 0."""
        out = np.zeros(xy.shape[:-1])
        g = (xy - self.lo) / _SHADOW_CELL
        inside = np.all((g >= 0) & (g <= np.array(self.soft.shape[::-1]) - 1), axis=-1)  # False for NaN too
        out[inside] = ndimage.map_coordinates(self.soft, [g[inside][:, 1], g[inside][:, 0]], order=1)
        return out

    def corners(self) -> np.ndarray:
        """(4, 3) world corners of the grid on the floor."""
        hi = self.lo + _SHADOW_CELL * (np.array(self.soft.shape[::-1]) - 1)
        return np.array([[x, y, 0.0] for x in (self.lo[0], hi[0]) for y in (self.lo[1], hi[1])])


def floor_shadow(mesh: Mesh, light: np.ndarray, params: ShadeParams) -> FloorShadow:
    """The body's soft shadow on the floor z = 0 under the key light ``light`` (unit, towards the lamp)."""
    v = mesh.vertices
    foot = v[:, :2] - (v[:, 2] / light[2])[:, None] * light[:2]  # along the light ray down to z = 0
    pad = 4.0 * params.shadow_blur + 2 * _SHADOW_CELL
    lo = foot.min(axis=0) - pad
    shape = np.ceil((foot.max(axis=0) + pad - lo) / _SHADOW_CELL).astype(int) + 1
    grid = (foot - lo) / _SHADOW_CELL
    cover = np.zeros(tuple(shape[::-1]))  # (y, x)
    for _, x, y in triangle_pixels(grid[mesh.faces], int(shape[0]), int(shape[1]), 0.5):
        cover[y, x] = 1.0
    return FloorShadow(ndimage.gaussian_filter(cover, params.shadow_blur / _SHADOW_CELL), lo)

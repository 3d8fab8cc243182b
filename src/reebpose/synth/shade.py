"""Colour images of the posed body in a furnished studio: what a real camera rig would record.

Per camera: a numpy z-buffer rasteriser of the posed mesh (the nearest face turned
to the camera wins each pixel), Gouraud-interpolated Lambert shading under a key
light plus ambient, per-vertex clothes and skin colours from anny's bone weights,
a soft shadow of the body on the floor, and a procedural room around the studio
(wooden floor, panelled and blotchy walls, fixed colour grain in the world). The
picture is rendered ``supersample`` times finer and box-filtered, so edge pixels
blend body and background as a lens would. A camera's noise model (per-channel
gain, Gaussian sensor noise) is the same for the frames and its clean plate, the
noise itself independent.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import ShadeParams
from ..core import Camera, Cameras, Mesh
from ..errors import InputError
from .render import _cross, _outward, triangle_pixels

#: Albedo (0-255 sRGB-ish) of each clothing region and the anny cmu_mb bones it covers.
REGIONS: dict[str, tuple[tuple[float, float, float], tuple[str, ...]]] = {
    "skin": ((214.0, 164.0, 132.0), ("Neck1", "LeftForeArm", "LeftHand", "LThumb", "LeftFingerBase", "LeftHandFinger1",
                                     "RightForeArm", "RightHand", "RThumb", "RightFingerBase", "RightHandFinger1", "Head")),
    "shirt": ((178.0, 48.0, 44.0), ("LowerBack", "Spine", "Spine1", "Neck", "LeftShoulder", "LeftArm",
                                     "RightShoulder", "RightArm")),
    "trousers": ((35.0, 50.0, 105.0), ("Hips", "LHipJoint", "RHipJoint", "LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg")),
    "shoes": ((32.0, 30.0, 30.0), ("LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase")),
}
HAIR = (58.0, 40.0, 28.0)  # dark brown, on the crown and the back of the head


@dataclass(frozen=True, eq=False)
class Backdrop:
    """One camera's empty room at the supersampled resolution, lit, without the person's shadow."""

    camera: Camera  # the supersampled camera
    room: np.ndarray  # (H, W, 3) the empty room's radiance at the camera's resolution (the plate before the sensor)
    ambient: np.ndarray  # (h, w, 3) radiance from the ambient light (plus the key light on walls and ceiling)
    key: np.ndarray  # (h, w, 3) the key light's part on the floor (0 elsewhere): what the body's shadow takes away
    floor_xy: np.ndarray  # (h, w, 2) world x, y of the floor point each pixel sees (NaN off the floor)
    gain: np.ndarray  # (3,) this camera's per-channel gain (white balance), shared by frames and plate


def body_albedo(body) -> np.ndarray:
    """(V, 3) per-vertex colour of an anny ``Body`` (synth.body) from each vertex's dominant bone."""
    idx = body.model.vertex_bone_indices.numpy()
    w = body.model.vertex_bone_weights.numpy()
    dominant = idx[np.arange(len(idx)), np.argmax(w, axis=1)]
    albedo = np.full((len(dominant), 3), REGIONS["skin"][0])
    for colour, bones in REGIONS.values():
        albedo[np.isin(dominant, [body.bone(b) for b in bones])] = colour
    head = body.bone("Head")
    h0, h1 = body.rest_heads[head], body.rest_tails[head]
    rel = body.rest_vertices - h0
    crown = rel[:, 2] > 0.55 * (h1[2] - h0[2])
    back = rel[:, 1] > 0.02  # the face looks at -y in anny's rest pose
    albedo[(dominant == head) & (crown | back)] = HAIR
    return albedo


def vertex_normals(mesh: Mesh) -> np.ndarray:
    """(V, 3) unit outward normals (area-weighted face normals)."""
    v = mesh.vertices[mesh.faces]
    fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    if not _outward(mesh):
        fn = -fn
    n = np.zeros_like(mesh.vertices)
    for k in range(3):
        np.add.at(n, mesh.faces[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def light_direction(params: ShadeParams) -> np.ndarray:
    """(3,) unit vector towards the key light."""
    az, el = np.radians(params.light_azimuth_deg), np.radians(params.light_elevation_deg)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def shaded_vertices(mesh: Mesh, albedo: np.ndarray, params: ShadeParams) -> np.ndarray:
    """(V, 3) Lambert radiance of every vertex: albedo (ambient + key max(0, n.l))."""
    lam = np.clip(vertex_normals(mesh) @ light_direction(params), 0.0, None)
    return albedo * (params.ambient + params.key * lam)[:, None]


def scaled(camera: Camera, factor: float) -> Camera:
    """The camera with ``factor`` times the pixels along each axis (2: 2 x 2 per pixel; 0.5: half the size).

    Pixel centres stay at integers: pixel u spans the finer pixels around ``factor * u + (factor - 1) / 2``.
    """
    if factor == 1:
        return camera
    K = camera.K.copy()
    K[:2] *= factor
    K[:2, 2] += (factor - 1) / 2.0
    return dataclasses.replace(camera, width=round(camera.width * factor), height=round(camera.height * factor), K=K)


def zbuffer(mesh: Mesh, camera: Camera, outward: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The face seen at every pixel centre, and its barycentric weights there.

    Returns
    -------
    face : (H, W) int, index into ``mesh.faces``; -1 where no face is seen.
    weights : (H, W, 3) float barycentric weights of the pixel centre in that face (0 where none).
    """
    uv, in_front = camera.project(mesh.vertices)
    depth = camera.to_camera(mesh.vertices)[:, 2]
    tri = uv[mesh.faces]
    turned = _cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) <= 0  # as render.render_silhouette
    if not (_outward(mesh) if outward is None else outward):
        turned = ~turned
    ids = np.flatnonzero(turned & np.all(in_front[mesh.faces], axis=1))
    w, h = camera.width, camera.height
    best = np.full(w * h, np.inf)
    face = np.full(w * h, -1)
    for t, x, y in triangle_pixels(tri[ids], w, h):
        if len(t) == 0:
            continue
        bary = barycentric(tri[ids[t]], x, y)
        d = np.einsum("ij,ij->i", bary, depth[mesh.faces[ids[t]]])
        flat = y * w + x
        order = np.lexsort((d, flat))
        first = order[np.r_[True, flat[order[1:]] != flat[order[:-1]]]]  # the nearest hit per pixel
        win = first[d[first] < best[flat[first]]]
        best[flat[win]], face[flat[win]] = d[win], ids[t[win]]
    face = face.reshape(h, w)
    py, px = np.nonzero(face >= 0)
    weights = np.zeros((h, w, 3))
    weights[py, px] = np.clip(barycentric(tri[face[py, px]], px, py), 0.0, 1.0)
    return face, weights


def barycentric(tri: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(N, 3) barycentric weights of the points (x, y) in the 2-D triangles ``tri`` (N, 3, 2)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    det = _cross(b - a, c - a)
    det = np.where(np.abs(det) > 1e-12, det, 1e-12)
    px, py = x - a[:, 0], y - a[:, 1]
    wb = (px * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * py) / det
    wc = ((b[:, 0] - a[:, 0]) * py - px * (b[:, 1] - a[:, 1])) / det
    return np.stack([1.0 - wb - wc, wb, wc], axis=1)


def crop(camera: Camera, left: int, top: int, width: int, height: int) -> Camera:
    """The camera seeing only the pixels [top, top + height) x [left, left + width) of ``camera``."""
    K = camera.K.copy()
    K[0, 2] -= left
    K[1, 2] -= top
    return dataclasses.replace(camera, width=width, height=height, K=K)


def _box(camera: Camera, points: np.ndarray, margin: int = 2) -> tuple[int, int, int, int]:
    """Rows r0:r1 and columns c0:c1 of ``camera``'s image holding the projected ``points`` (N, 3), plus a margin."""
    uv, in_front = camera.project(points)
    if not np.all(in_front):
        return 0, camera.height, 0, camera.width
    lo = np.floor(uv.min(axis=0)).astype(int) - margin
    hi = np.ceil(uv.max(axis=0)).astype(int) + margin + 1
    c0, r0 = np.maximum(lo, 0)
    c1, r1 = np.minimum(hi, [camera.width, camera.height])
    return int(r0), int(max(r1, r0 + 1)), int(c0), int(max(c1, c0 + 1))


def downsample(image: np.ndarray, s: int) -> np.ndarray:
    """Box-filter an (s H, s W, ...) image to (H, W, ...)."""
    if s == 1:
        return image
    h, w = image.shape[0] // s, image.shape[1] // s
    return image.reshape(h, s, w, s, *image.shape[2:]).mean(axis=(1, 3))


def sensor(radiance: np.ndarray, backdrop: Backdrop, params: ShadeParams, rng: np.random.Generator) -> np.ndarray:
    """(H, W, 3) uint8: the camera's gain, Gaussian sensor noise, quantisation."""
    noisy = radiance * backdrop.gain + rng.normal(0.0, params.noise_sigma, radiance.shape)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


class ColourStudio:
    """Renders a sequence's colour frames and clean plates for a fixed camera rig.

    Parameters
    ----------
    cameras : the rig (camera order = the order of the images returned).
    albedo : (V, 3) per-vertex colour of the body (:func:`body_albedo`).
    centre : (3,) the capture volume's centre (the room is built around it).
    """

    def __init__(self, cameras: Cameras, albedo: np.ndarray, centre: np.ndarray, params: ShadeParams = ShadeParams()):
        from .backdrop import backdrop

        if params.supersample < 1 or params.noise_sigma < 0:
            raise InputError(f"ShadeParams: supersample must be >= 1 and noise_sigma >= 0, got {params.supersample} and "
                             f"{params.noise_sigma}")
        self.cameras, self.albedo, self.params = cameras, np.asarray(albedo, float), params
        self.backdrops = [backdrop(scaled(cam, params.supersample), np.asarray(centre, float), params, k)
                          for k, cam in enumerate(cameras)]

    def plates(self) -> list[np.ndarray]:
        """(H, W, 3) uint8 clean plate per camera (the empty room, independent noise)."""
        return [sensor(b.room, b, self.params, self._rng(-1, k)) for k, b in enumerate(self.backdrops)]

    def frame(self, mesh: Mesh, index: int) -> list[np.ndarray]:
        """(H, W, 3) uint8 image per camera of the body ``mesh`` (its vertices in anny order) at frame ``index``.

        Only the box around the body and its shadow is rendered finely; the rest is the plate's radiance.
        """
        from .backdrop import floor_shadow

        s, outward = self.params.supersample, _outward(mesh)
        colours = shaded_vertices(mesh, self.albedo, self.params)
        shadow = floor_shadow(mesh, light_direction(self.params), self.params)
        points = np.concatenate([mesh.vertices, shadow.corners()])
        out = []
        for k, (cam, b) in enumerate(zip(self.cameras, self.backdrops)):
            r0, r1, c0, c1 = _box(cam, points)
            hi = slice(r0 * s, r1 * s), slice(c0 * s, c1 * s)
            room = b.ambient[hi] + b.key[hi] * (1.0 - self.params.shadow_opacity * shadow.strength(b.floor_xy[hi]))[..., None]
            face, weights = zbuffer(mesh, crop(b.camera, c0 * s, r0 * s, (c1 - c0) * s, (r1 - r0) * s), outward)
            py, px = np.nonzero(face >= 0)
            room[py, px] = np.einsum("ij,ijk->ik", weights[py, px], colours[mesh.faces[face[py, px]]])
            image = b.room.copy()
            image[r0:r1, c0:c1] = downsample(room, s)
            out.append(sensor(image, b, self.params, self._rng(index, k)))
        return out

    def _rng(self, frame: int, camera: int) -> np.random.Generator:
        return np.random.default_rng([self.params.seed, frame + 1, camera])  # frame -1: the plates


def write_image(image: np.ndarray, path: str | os.PathLike) -> None:
    """Write an (H, W, 3) uint8 image as PNG, atomically (parents created)."""
    import io

    from PIL import Image

    from ..io.atomic import atomic_write_bytes

    buf = io.BytesIO()
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(buf, format="PNG", compress_level=1)  # noisy frames barely compress
    atomic_write_bytes(Path(path), buf.getvalue())

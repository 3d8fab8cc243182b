"""The anny body (MakeHuman-based, Apache-2.0) on its ``cmu_mb`` rig, posed by bone orientations.

anny builds its model data once (about a minute per topology on one core)
and caches it; we point its cache at ``$REEBPOSE_CACHE/anny`` so one cache
directory holds everything the project builds. Its world is z up, metres,
the person facing -y with their left at +x, the rig's names are the person's
own sides (``LeftArm`` is at +x).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import JOINT_NAMES, TIP_NAMES, Mesh
from ..errors import InputError, require

#: Body shapes selectable by ``--body``: anny phenotype values (0..1, 0.5 = average).
BODIES: dict[str, dict[str, float]] = {
    "default": {},  # anny's average adult: 1.63 m, 51 kg
    "tall_heavy": {"gender": 0.8, "height": 0.75, "weight": 0.9},  # 1.85 m, 72 kg (volume x 1000 kg/m3)
    "short_slim": {"gender": 0.2, "height": 0.25, "weight": 0.25},  # 1.41 m, 37 kg: held out (the fit was tuned on the two above)
    "heavy": {"gender": 0.6, "age": 0.6, "weight": 0.9, "muscle": 0.2},  # 1.74 m, 84 kg: held out too
}
RIG = "cmu_mb"  # CMU-style bone names (Hips, LeftUpLeg, ...), what the mocap retarget maps to
TOPOLOGY = "anny-noeyes-notongue"  # one closed genus-0 surface (with eyes it is 4 bodies)

#: The 15 joints from the posed rig (formats.md): (bone, "head" | "tail").
_JOINT_BONES: dict[str, tuple[str, str]] = {
    "neck": ("Neck", "head"), "head": ("Head", "tail"),
    "left_shoulder": ("LeftArm", "head"), "left_elbow": ("LeftForeArm", "head"), "left_wrist": ("LeftHand", "head"),
    "right_shoulder": ("RightArm", "head"), "right_elbow": ("RightForeArm", "head"), "right_wrist": ("RightHand", "head"),
    "left_hip": ("LeftUpLeg", "head"), "left_knee": ("LeftLeg", "head"), "left_ankle": ("LeftFoot", "head"),
    "right_hip": ("RightUpLeg", "head"), "right_knee": ("RightLeg", "head"), "right_ankle": ("RightFoot", "head"),
}
#: Each tip is the rest vertex of these bones lying farthest along the direction (from, to).
_TIP_REGIONS: dict[str, tuple[tuple[str, ...], tuple[str, str], tuple[str, str]]] = {
    "head_tip": (("Head",), ("Head", "head"), ("Head", "tail")),
    "left_hand_tip": (("LeftHand", "LeftFingerBase", "LeftHandFinger1"), ("LeftHand", "head"), ("LeftHandFinger1", "tail")),
    "right_hand_tip": (("RightHand", "RightFingerBase", "RightHandFinger1"), ("RightHand", "head"), ("RightHandFinger1", "tail")),
    "left_foot_tip": (("LeftFoot", "LeftToeBase"), ("LeftFoot", "head"), ("LeftToeBase", "tail")),
    "right_foot_tip": (("RightFoot", "RightToeBase"), ("RightFoot", "head"), ("RightToeBase", "tail")),
}


def cache_dir() -> Path:
    """The project's cache: ``$REEBPOSE_CACHE``, else ``~/.cache/reebpose``."""
    return Path(os.environ.get("REEBPOSE_CACHE") or Path.home() / ".cache" / "reebpose")


@dataclass(frozen=True, eq=False)
class Posed:
    """Bodies posed for N frames (world metres, z up)."""

    vertices: np.ndarray  # (N, V, 3)
    heads: np.ndarray  # (N, B, 3) bone heads
    tails: np.ndarray  # (N, B, 3) bone tails
    joints: np.ndarray  # (N, 15, 3) in JOINT_NAMES order
    tips: np.ndarray  # (N, 5, 3) in TIP_NAMES order


@dataclass(frozen=True, eq=False)
class Body:
    """One anny body shape on the cmu_mb rig, at rest; :meth:`pose` skins it."""

    name: str
    model: object  # the anny torch module
    phenotype: dict
    bone_names: tuple[str, ...]
    parents: np.ndarray  # (B,) parent bone, -1 for the root (Hips)
    rest_heads: np.ndarray  # (B, 3)
    rest_tails: np.ndarray  # (B, 3)
    rest_frames: np.ndarray  # (B, 3, 3) each bone's rest orientation (its y axis along the bone)
    rest_vertices: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3) int, a closed surface
    tip_vertices: np.ndarray  # (5,) vertex index of each tip, TIP_NAMES order

    def bone(self, name: str) -> int:
        return self.bone_names.index(name)

    @property
    def rest_mesh(self) -> Mesh:
        return Mesh(self.rest_vertices, self.faces)

    def pose(self, rotations: np.ndarray, root: np.ndarray, batch: int = 64) -> Posed:
        """Skin the body.

        Parameters
        ----------
        rotations : (N, B, 3, 3) each bone's world rotation from its rest pose.
        root : (N, 3) world position of the root bone's head (the Hips).
        """
        torch = require("torch", "synth")
        rotations = np.asarray(rotations, float)
        D = rotations @ self.rest_frames  # the posed bones' world orientations ('world-orient')
        out = {k: [] for k in ("vertices", "bone_heads", "bone_tails")}
        for s in range(0, len(D), batch):
            delta = np.zeros((len(D[s:s + batch]), len(self.bone_names), 4, 4))
            delta[:, :, :3, :3], delta[:, :, 3, 3] = D[s:s + batch], 1.0
            delta[:, 0, :3, 3] = root[s:s + batch]
            with torch.no_grad():
                res = self.model(
                    torch.as_tensor(delta, dtype=torch.float32), phenotype_kwargs=self.phenotype,
                    pose_parameterization="world-orient", return_bone_ends=True,
                )
            for k in out:
                out[k].append(res[k].double().numpy())
        v, h, t = (np.concatenate(out[k]) for k in ("vertices", "bone_heads", "bone_tails"))
        return Posed(v, h, t, self.joints(h, t), v[:, self.tip_vertices])

    def joints(self, heads: np.ndarray, tails: np.ndarray) -> np.ndarray:
        """(N, 15, 3) the formats.md joints from posed bone heads and tails (N, B, 3)."""
        out = np.empty(heads.shape[:-2] + (len(JOINT_NAMES), 3))
        for k, name in enumerate(JOINT_NAMES):
            if name == "pelvis":  # midpoint of the hip joints
                out[..., k, :] = 0.5 * (heads[..., self.bone("LeftUpLeg"), :] + heads[..., self.bone("RightUpLeg"), :])
            else:
                bone, end = _JOINT_BONES[name]
                out[..., k, :] = (heads if end == "head" else tails)[..., self.bone(bone), :]
        return out


#: anny's phenotype values a body spec may set (``body_phenotype``).
PHENOTYPE_KEYS = ("gender", "age", "muscle", "weight", "height", "proportions")


def body_phenotype(spec: str) -> dict[str, float]:
    """The anny phenotype of a body spec: a name of :data:`BODIES`, or ``key=value`` pairs joined by ``+``
    (keys of :data:`PHENOTYPE_KEYS`, values 0..1; the others stay 0.5, anny's average), e.g.
    ``proportions=0.1+weight=0.7``: any body, not only the four named ones."""
    if spec in BODIES:
        return dict(BODIES[spec])
    if "=" not in spec:
        raise InputError(f"unknown body {spec!r}; choose one of {sorted(BODIES)} or give anny phenotype values "
                         f"as key=value pairs joined by '+' (keys {list(PHENOTYPE_KEYS)}, values 0..1)")
    phenotype: dict[str, float] = {}
    for item in spec.split("+"):
        key, _, text = item.partition("=")
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if key not in PHENOTYPE_KEYS or not 0.0 <= value <= 1.0 or key in phenotype:
            raise InputError(f"body {spec!r}: {item!r} must be key=value once per key, with a key of "
                             f"{list(PHENOTYPE_KEYS)} and a value from 0 to 1")
        phenotype[key] = value
    return phenotype


@functools.lru_cache(maxsize=4)
def load_body(name: str = "default") -> Body:
    """The anny body ``name`` (a body spec, ``body_phenotype``); built once, then read from the cache."""
    phenotype = body_phenotype(name)
    torch = require("torch", "synth")
    model = _anny_model()
    with torch.no_grad():
        rest = model(phenotype_kwargs=phenotype, return_bone_ends=True)
    names = tuple(model.bone_labels)
    parents = np.array([int(p) for p in model.bone_parents], dtype=int)
    parents[0] = -1
    heads, tails = rest["rest_bone_heads"][0].double().numpy(), rest["rest_bone_tails"][0].double().numpy()
    verts = rest["rest_vertices"][0].double().numpy()
    body = Body(
        name=name, model=model, phenotype=phenotype, bone_names=names, parents=parents,
        rest_heads=heads, rest_tails=tails, rest_frames=rest["rest_bone_poses"][0, :, :3, :3].double().numpy(),
        rest_vertices=verts, faces=model.faces.numpy().astype(np.int64), tip_vertices=np.zeros(5, dtype=int),
    )
    object.__setattr__(body, "tip_vertices", _tip_vertices(body, model))
    return body


@functools.lru_cache(maxsize=1)
def _anny_model():
    import contextlib
    import io

    require("torch", "synth")
    anny_paths = require("anny.paths", "synth")
    anny_paths.set_anny_cache_path(cache_dir() / "anny")
    with contextlib.redirect_stdout(io.StringIO()):  # warp's start-up banner on CPU-only machines
        anny = require("anny", "synth")
        model = anny.Anny(rig=RIG, topology=TOPOLOGY)
        try:
            import warp

            warp.config.log_level = warp.LOG_WARNING  # not its per-kernel "Module ... load" lines
        except ImportError:  # anny without warp skins in torch
            pass
    return model


def _tip_vertices(body: Body, model) -> np.ndarray:
    idx = model.vertex_bone_indices.numpy()
    w = model.vertex_bone_weights.numpy()
    dominant = idx[np.arange(len(idx)), np.argmax(w, axis=1)]
    out = []
    for tip in TIP_NAMES:
        bones, (b0, e0), (b1, e1) = _TIP_REGIONS[tip]
        region = np.flatnonzero(np.isin(dominant, [body.bone(b) for b in bones]))
        start = (body.rest_heads if e0 == "head" else body.rest_tails)[body.bone(b0)]
        end = (body.rest_heads if e1 == "head" else body.rest_tails)[body.bone(b1)]
        along = (body.rest_vertices[region] - start) @ (end - start)
        out.append(int(region[np.argmax(along)]))
    return np.array(out, dtype=int)

"""Frozen parameter dataclasses: the only home of defaults.

Each step takes its own params object; the CLI builds its flags from these
fields (``reebpose.commands.flags``), so a default lives here and nowhere else.
Every field says why it has its value.
"""

from __future__ import annotations

from dataclasses import dataclass


# --- hull -----------------------------------------------------------------
@dataclass(frozen=True)
class HullParams:
    min_cameras: int = 0  # a voxel is kept when seen inside by all cameras but this many (0 = strict visual hull)


# --- surface --------------------------------------------------------------
@dataclass(frozen=True)
class SurfaceParams:
    min_component_share: float = 0.0  # 0 = keep only the largest connected part (the person)


# --- geodesic -------------------------------------------------------------
@dataclass(frozen=True)
class GeodesicParams:
    base_points: int = 150  # Hilaga et al. 2001 use ~150 well-spread base points


# --- reeb -----------------------------------------------------------------
@dataclass(frozen=True)
class ReebParams:
    levels: int = 32  # mu ranges of the finest resolution (aMRG-style)


# --- fit ------------------------------------------------------------------
@dataclass(frozen=True)
class FitParams:
    method: str = "improved"  # "paper", "improved" or "baseline"
    search_half_angle_deg: float = 15.0  # paper eqs. 9-10: +-delta_eps around v_t


# --- sequence -------------------------------------------------------------
@dataclass(frozen=True)
class SequenceParams:
    workers: int = 0  # 0 = all cores
    retries: int = 1  # a frame whose worker died is retried this many times


# --- synth ----------------------------------------------------------------
@dataclass(frozen=True)
class SynthParams:
    fps: float = 30.0  # studio rate; the CMU clips (120 fps) are resampled to it
    cameras: int = 8  # a ring of 8 cameras, as in common multi-view studios
    width: int = 640
    height: int = 480
    voxel_size: float = 0.01  # 1 cm, the benchmark resolution
    body: str = "default"  # an anny body shape of reebpose.synth.body.BODIES: default (1.63 m) or tall_heavy (1.85 m)
    ring_clearance: float = 2.5  # metres from the capture volume's half-diagonal to the camera ring
    camera_height: float = 2.0  # metres: cameras slightly above head height, looking down at the volume centre
    volume_margin: float = 0.15  # metres of free space around the body's furthest reach in the capture volume
    conservative_silhouettes: bool = True  # a pixel partly covered by the body is person (as matting keeps edges)
    align_hip_offsets: bool = False  # True lays LHipJoint/RHipJoint along the actor's: swings anny's thighs into each other
    write_meshes: bool = True  # also write meshes/NNNNNN.ply (the posed body) and body_voxels/ (its exact voxels)

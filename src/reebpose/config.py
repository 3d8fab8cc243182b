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


# --- export (poses.bvh) ------------------------------------------------------
@dataclass(frozen=True)
class BvhParams:
    up: str = "y"  # the file's up axis: Blender's BVH importer expects Y up by default
    units: str = "m"  # m, cm, mm or in; Blender's importer (scale 1.0) reads metres


# --- sequence -------------------------------------------------------------
@dataclass(frozen=True)
class SequenceParams:
    workers: int = 0  # 0 = all cores
    retries: int = 1  # a frame whose worker died is retried this many times


# --- bench ----------------------------------------------------------------
@dataclass(frozen=True)
class BenchParams:
    clips: str = "cmu_05_06,cmu_131_03,cmu_55_01"  # the three CMU takes of shared/data: three subjects, three skeleton styles
    frames: int = 10  # frames per clip and resolution: a median and a 90th percentile in minutes on 2 cores
    start: int = 0  # first frame of each clip (at the synth frame rate)
    voxel_sizes: str = "0.02,0.01"  # the two benchmark resolutions (m): 2 cm and the paper-like 1 cm
    methods: str = "paper,improved,baseline"  # fit methods compared side by side
    peers: bool = True  # also time kimimaro's TEASAR and scikit-image's skeletonize on the same volumes
    teasar_const_mm: float = 50.0  # TEASAR invalidation ball: drops finger-size spurs, keeps the limbs
    tip_radius: float = 0.1  # a body tip counts as found by a skeleton end within 10 cm of it


# --- synth ----------------------------------------------------------------
@dataclass(frozen=True)
class SynthParams:
    fps: float = 30.0  # studio rate; the CMU clips (120 fps) are resampled to it
    cameras: int = 8  # a ring of 8 cameras, as in common multi-view studios
    width: int = 640
    height: int = 480
    voxel_size: float = 0.01  # 1 cm, the benchmark resolution
    body: str = "default"

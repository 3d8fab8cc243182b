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
    search_step_deg: float = 3.0  # the paper's grid step: 11 x 11 directions within +-15 degrees
    cell: float = 0.02  # voxels pooled into 2 cm cells for scoring: 8x fewer points at 1 cm, same counts
    tip_match_distance: float = 0.15  # a fitted tip this close to a leaf node (m) counts as matched (paper 3.2)
    downstream_slack: float = 0.05  # m: a child's far node may lie this much closer to the root than its near node (graph noise)
    exclusive: bool = True  # improved: score only voxels no fitted part explains yet (parts stop sharing voxels)
    shell_weight: float = 0.5  # improved: minus this x voxels in the ring r..1.5r (an axis buried in the torso has a full ring)
    first_step_deg: float = 20.0  # improved: the pattern search's first ring; wide, so a far-off v_t still converges
    last_step_deg: float = 1.5  # improved: stop when the ring is this small (1.5 deg x 0.45 m = 1 cm at the wrist)
    candidates: int = 3  # improved: sphere intersections kept per part, for backtracking
    min_fill: float = 0.35  # improved: a child filled less than this share of its cylinder counts as failed
    baseline_half_angle_deg: float = 30.0  # baseline: each part searched within this cone of its previous direction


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
    body: str = "default"

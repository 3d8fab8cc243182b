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
    crop: bool = True  # return only the grid block around the hull (+1 empty voxel): same voxels, 20 MB less per 1 cm frame


@dataclass(frozen=True)
class CalibCheckParams:
    voxel_size: float = 0.02  # metres; the check carves C + 1 hulls per frame, 2 cm keeps that about a second
    frames: int = 3  # frames checked, spread over the sequence (a pose can hide an error a movement shows)
    consistent_share: float = 0.97  # every silhouette explained at least this much = calibration agrees (measured 0.994 on a true rig)
    unexplained_ratio: float = 0.5  # without the suspect at most this share of the pixels left unexplained without any other camera (measured <= 0.4 at 2 deg)


@dataclass(frozen=True)
class SilhouetteParams:
    chroma_threshold: float = 0.12  # colour change (relative to the background's brightness) that marks the person
    shadow_low: float = 0.45  # a pixel darkened to no less than this share of the background, same colour = shadow
    bright_high: float = 1.25  # brighter than this share of the background = person (a light shirt on a dark wall)
    dark_level: float = 12.0  # grey levels (0-255) below which colour is unreliable: the absolute difference decides
    dark_threshold: float = 30.0  # grey levels of absolute difference that mark the person where the background is dark
    open_radius: int = 0  # pixels; 0 = no opening: even 1 px erases forearms 2-3 px wide (the component filter drops specks)
    close_radius: int = 1  # pixels; closing fills cracks; 2+ px also fills the gaps between arm and body (measured IoU 0.99 / 0.98 / 0.96 at 1 / 2 / 3)
    min_component_share: float = 0.02  # components smaller than this share of the largest are dropped: specks go, a limb cut off by a crack stays
    fill_holes: bool = False  # False: gaps between arm and body are real holes of the silhouette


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
    body: str = "default"

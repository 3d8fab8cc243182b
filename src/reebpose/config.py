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


# --- surface --------------------------------------------------------------
@dataclass(frozen=True)
class SurfaceParams:
    min_component_share: float = 0.0  # 0 = keep only the largest connected part (the person)
    fill_cavities: bool = True  # closed holes inside the body would add an inner surface with its own mu
    coarse_level: float = 0.25  # iso-level of the block-averaged occupancy: 0.5 erodes parts thinner than a block (a 1.5 cm hand vanished: its leaf sat 8 cm short); 0.25 keeps them, ~5 mm fatter
    mesh_spacing: float = 0.02  # metres per marching-cubes cell (finer voxels are block-averaged): mu is smooth, and 1 cm bodies would give 4x the vertices


# --- geodesic -------------------------------------------------------------
@dataclass(frozen=True)
class GeodesicParams:
    base_points: int = 16  # measured (README): with clusters, mu's error vs exact is flat from 16 up (Hilaga et al. used 150); 0 = every vertex
    cluster_size: float = 0.035  # metres; Dijkstra on 3.5 cm vertex clusters: 3x faster than on a 2 cm mesh, max error of mu 0.039 instead of 0.022 (0 = on the mesh)
    graph: str = "diagonals"  # "edges" or "diagonals" (edges + quad diagonals): measured to cut the graph's metric error by 3x for 2x the cost


# --- reeb -----------------------------------------------------------------
@dataclass(frozen=True)
class ReebParams:
    levels: int = 32  # mu ranges (aMRG-style; a power of 2 so L/2 is the parent resolution): ~3 cm bands along a limb
    root_range: float = 0.1  # the lowest range is [0, 0.1): mu is flat round the waist, so a thin first range would cut the trunk's band into front and back patches
    smooth_iterations: int = 3  # 1-ring averages of mu before cutting it into ranges: graph distances are jagged, and jagged mu cuts bands into specks
    min_region_area: float = 0.002  # m^2 (20 cm^2, ~6 vertices at 2 cm): smaller regions are specks of a band edge, absorbed by a neighbour
    prune_mu: float = 0.06  # a tip branch rising less than this in mu above its junction is noise (2 ranges); the head rises ~0.2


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
    start_method: str = "forkserver"  # local workers start from a clean server process: safe when the parent has threads, unlike fork
    assemble_every: float = 30.0  # seconds between rewrites of poses.json/csv/bvh during a run, so they can be read mid-run (0 = at the end only)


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


# --- viewer ---------------------------------------------------------------
@dataclass(frozen=True)
class SceneParams:
    max_voxels: int = 6000  # coarse shell voxels kept per frame: keeps frame changes quick and the HTML small (~0.1 MB a frame)
    max_faces: int = 6000  # decimated surface triangles per frame, for the same reason
    decimals: int = 4  # scene coordinates rounded to 0.1 mm: far below any voxel size, keeps the JSON small


# --- synth ----------------------------------------------------------------
@dataclass(frozen=True)
class SynthParams:
    fps: float = 30.0  # studio rate; the CMU clips (120 fps) are resampled to it
    cameras: int = 8  # a ring of 8 cameras, as in common multi-view studios
    width: int = 640
    height: int = 480
    voxel_size: float = 0.01  # 1 cm, the benchmark resolution
    body: str = "default"

"""estimate(): the steps in order. Only this module knows the order.

silhouettes + cameras --hull--> Voxels --surface--> Mesh --geodesic--> mu
--reeb--> ReebGraph --fit--> Pose
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from . import fit, geodesic, health, hull, reeb, surface
from .body import BodyModel
from .config import BodyParams, FitParams, GeodesicParams, HealthParams, HullParams, ReebParams, SurfaceParams
from .core import FrameInput, FrameResult, Grid, Mesh, Pose, ReebGraph, Voxels
from .errors import InputError, ReebposeError


@dataclass(frozen=True)
class PipelineParams:
    """The parameters of every step, in one object that crosses process boundaries."""

    hull: HullParams = field(default_factory=HullParams)
    surface: SurfaceParams = field(default_factory=SurfaceParams)
    geodesic: GeodesicParams = field(default_factory=GeodesicParams)
    reeb: ReebParams = field(default_factory=ReebParams)
    fit: FitParams = field(default_factory=FitParams)
    health: HealthParams = field(default_factory=HealthParams)
    body: BodyParams = field(default_factory=BodyParams)


@dataclass
class Stages:
    """One frame's intermediate results (for pictures and the viewer) and per-step timings in ms."""

    voxels: Voxels | None = None
    mesh: Mesh | None = None
    mu: np.ndarray | None = None
    graph: ReebGraph | None = None
    pose: Pose | None = None
    timings: dict = field(default_factory=dict)
    health: dict = field(default_factory=dict)  # health.select_person's choice and the frame's health check

    def timed(self, name: str, fn: Callable, *args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        self.timings[name] = round((time.perf_counter() - t0) * 1000.0, 3)
        return out


def frame_voxels(frame: FrameInput, grid: Grid | None, params: PipelineParams, stages: Stages) -> Voxels:
    """The frame's voxels: given (or voxelised from a mesh by io), else carved from silhouettes."""
    if frame.voxels is not None:
        return frame.voxels
    if frame.silhouettes is not None and frame.cameras is not None:
        if grid is None:
            raise InputError(f"{frame.source}: silhouettes need 'voxel_size' and 'bounds' in sequence.json")
        carved = stages.timed("hull", hull.carve, frame.cameras, frame.silhouettes, grid, params.hull)
        if carved.count == 0:
            raise InputError(f"{len(frame.silhouettes)} silhouettes: no person found: {empty_hull_reason(frame)}")
        return carved
    raise InputError(f"{frame.source or 'frame'}: frame {frame.index} has no voxels and no silhouettes with cameras")


def empty_hull_reason(frame: FrameInput) -> str:
    """Why carving the frame's silhouettes left no voxel, as far as the masks tell."""
    empty = [name for name, mask in zip(frame.cameras.names, frame.silhouettes) if not np.any(mask)]
    if len(empty) == len(frame.silhouettes):
        return "every camera's silhouette is empty"
    if empty:
        return f"the silhouettes of {', '.join(empty)} are empty, and every camera must see the person"
    return ("no voxel of the grid lies inside every camera's silhouette: check that cameras.json (K, R, t: t in metres, "
            "as the bounds) and sequence.json's bounds hold the person; `reebpose calibration check SEQ` names a "
            "camera that disagrees with the others")


def skeleton_stages(frame: FrameInput, params: PipelineParams = PipelineParams(), grid: Grid | None = None,
                    with_graph: bool = True, up: np.ndarray | None = None) -> Stages:
    """The steps before the fit: voxels (the one person's), and (``with_graph``) surface, mu and the Reeb graph."""
    stages = Stages()
    where = frame.source or f"frame {frame.index}"
    voxels = frame_voxels(frame, grid, params, stages).require_nonempty(where)
    centre = None if grid is None else grid.origin + grid.spacing * (np.array(grid.shape) - 1) / 2
    stages.voxels, person = stages.timed("persons", health.select_person, voxels, params.health, centre, up)
    stages.health["person"] = person
    if with_graph:
        stages.mesh = stages.timed("surface", surface.extract_surface, stages.voxels, params.surface)
        stages.mu = stages.timed("mu", geodesic.integral_geodesic, stages.mesh, params.geodesic)
        stages.graph = stages.timed("reeb", reeb.reeb_graph, stages.mesh, stages.mu, params.reeb)
    return stages


def run_stages(frame: FrameInput, body: BodyModel, params: PipelineParams = PipelineParams(), grid: Grid | None = None,
               up: np.ndarray | None = None, previous: Pose | None = None, seeds: Sequence[Pose] = ()) -> Stages:
    """Every step for one frame, keeping the intermediate results.

    ``previous`` is used only by ``method="baseline"`` (the paper's tracker, which skips the graph); ``seeds``
    (neighbouring frames' fits, ``reseed``) only by ``method="improved"``.
    """
    t0 = time.perf_counter()
    baseline = params.fit.method == "baseline"
    stages = skeleton_stages(frame, params, grid, with_graph=not baseline, up=up)
    stages.health.update(stages.timed("health", health.frame_health, stages.voxels, frame, grid, body.height, params.health,
                                      up))
    if baseline:
        from .baseline import fit_from_previous

        stages.pose = stages.timed("fit", fit_from_previous, stages.voxels, body, previous, params.fit, up=up)
    else:
        stages.pose = stages.timed("fit", fit.fit_pose, stages.graph, stages.voxels, body, params.fit, up=up, seeds=seeds)
    stages.timings["total"] = round((time.perf_counter() - t0) * 1000.0, 3)
    return stages


def result_of(index: int, stages: Stages) -> FrameResult:
    """The frame's result with its timings and Reeb-graph statistics."""
    extras: dict = {"timings_ms": dict(stages.timings)}
    if stages.health:
        extras["health"] = stages.health
    if stages.graph is not None:
        g = stages.graph
        extras["reeb"] = {"nodes": g.n_nodes, "edges": int(len(g.edges)), "leaves": len(g.leaves), "loops": int(g.loops)}
    return FrameResult(index=index, status="ok", pose=stages.pose, extras=extras)


def estimate_frame(frame: FrameInput, body: BodyModel, params: PipelineParams = PipelineParams(),
                   grid: Grid | None = None, up: np.ndarray | None = None, previous: Pose | None = None) -> FrameResult:
    """One frame -> FrameResult; a ReebposeError becomes a failed frame, never an exception."""
    try:
        stages = run_stages(frame, body, params, grid, up, previous)
    except ReebposeError as exc:
        return FrameResult(index=frame.index, status="failed", error=str(exc))
    return result_of(frame.index, stages)

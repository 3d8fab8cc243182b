"""ReebGraph + Voxels -> Pose: the articulated cylinder fit (paper section 3).

``fit_pose`` dispatches on ``params.method``: ``"paper"`` (``fit_paper.py``, the
paper as written), ``"improved"`` (``fit_improved.py``, our changes, each kept
because a measurement showed it helps) or ``"baseline"`` (``baseline.py``: no
graph, a standard pose placed on the voxels). ``cylinder_mask`` and
``coverage`` (eqs. 2 and 11) live in ``cylinders.py`` and are re-exported here.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from .body import BodyModel
from .config import FitParams
from .core import Pose, ReebGraph, Voxels
from .cylinders import VoxelCloud, coverage, covered_mask, cylinder_mask, cylinder_overlap
from .errors import EstimationError, InputError
from .kinematics import state_from_pose

METHODS: tuple[str, ...] = ("paper", "improved", "baseline")

__all__ = ["METHODS", "fit_pose", "cylinder_mask", "coverage", "covered_mask"]


def fit_pose(graph: ReebGraph | None, voxels: Voxels, body: BodyModel, params: FitParams = FitParams(),
             up: np.ndarray | None = None, seeds: Sequence[Pose] = ()) -> Pose:
    """Fit the 11-cylinder model to one frame.

    Parameters
    ----------
    graph : the frame's Reeb graph (not used by ``method="baseline"``).
    voxels : the frame's voxels (metres).
    body : cylinder sizes.
    params : ``params.method`` picks the fit.
    up : (3,) world up, optional; only a prior (the improved fit's tie-breaks), never required.
    seeds : fits of the frames around (the improved fit only): each is one more start, kept if its fit
        overlaps the voxels more (``reseed.reseed_suspects``).

    Returns
    -------
    Pose : 15 joints (core.JOINT_NAMES), 11 cylinders, coverage E_f (eq. 11); ``extras`` holds
        ``status`` ("ok", or "partial" when a part found no sub-skeleton), ``method``, ``fit_seconds``,
        ``overlap`` (the cylinders' intersection over union with the voxels, ``cylinders.cylinder_overlap``:
        what ``quality.mark_suspect`` compares over a sequence).
    """
    if params.method not in METHODS:
        raise InputError(f"fit method must be one of {list(METHODS)}, got {params.method!r}")
    voxels.require_nonempty("fit")
    t0 = time.perf_counter()
    cloud = VoxelCloud(voxels, params.cell)
    if params.method == "baseline":
        from .baseline import fit_state_from_previous

        state, info = fit_state_from_previous(cloud, body, None, params, up)
    else:
        if graph is None or graph.n_nodes == 0:
            raise EstimationError(f"fit ({params.method}): the Reeb graph is empty; it is needed to start the fit")
        if params.method == "paper":
            from .fit_paper import fit_pose_paper as run
        else:
            from .fit_improved import fit_pose_improved as run
        if params.method == "paper":
            state, info = run(graph, cloud, body, params)
        else:
            state, info = run(graph, cloud, body, params, up, [state_from_pose(body, p) for p in seeds])
    seconds = time.perf_counter() - t0
    status = "partial" if info.get("failed_parts") else "ok"
    return pose_of(state, voxels, cloud, {"status": status, "method": params.method, "fit_seconds": seconds, **info})


def pose_of(state, voxels: Voxels, cloud: VoxelCloud, extras: dict) -> Pose:
    """A fitted ``kinematics.PoseState`` as a Pose: its coverage E_f (eq. 11), and its ``overlap`` with the voxels
    (``cylinders.cylinder_overlap``) in ``extras`` (unless the fit already put it there: the improved fit compares
    its hypotheses by it)."""
    cylinders = state.cylinders()
    value = extras["overlap"] if "overlap" in extras else cylinder_overlap(cloud, cylinders)
    return state.to_pose(coverage(voxels, cylinders), {**extras, "overlap": value})

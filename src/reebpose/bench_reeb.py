"""Benchmarks of the skeleton-graph steps: timing per step against a peer skeletoniser, and mu's accuracy.

``run(volumes)`` times surface -> mu -> Reeb graph on each volume (median and
p90 per step, pinned to one core) and, on the same volumes, a peer
skeletoniser (kimimaro's TEASAR and/or scikit-image's 3-D thinning).
``mu_accuracy(mesh)`` compares mu from each geodesic method with the exact
all-pairs value (exact polyhedral geodesics, MMP, via ``pygeodesic``).
``python -m reebpose.bench_reeb`` runs both and prints the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable, Iterable, Sequence
from contextlib import contextmanager

import numpy as np

from .config import GeodesicParams, ReebParams, SurfaceParams
from .core import Mesh, Voxels
from .errors import require
from .geodesic import integral_geodesic, normalise
from .reeb import reeb_graph
from .surface import extract_surface

#: Peer skeletonisers ``run`` knows, by name.
PEERS: tuple[str, ...] = ("kimimaro", "skimage")


@contextmanager
def one_core():
    """Pin this process to one CPU while the block runs (Linux; elsewhere a no-op)."""
    if not hasattr(os, "sched_getaffinity"):
        yield
        return
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(before)})
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


def summary(seconds: Sequence[float]) -> dict[str, float]:
    """Median and 90th percentile, in milliseconds."""
    ms = 1000.0 * np.asarray(seconds, dtype=float)
    return {"median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)), "n": int(len(ms))}


def time_steps(voxels: Voxels, surface: SurfaceParams = SurfaceParams(), geodesic: GeodesicParams = GeodesicParams(),
               reeb: ReebParams = ReebParams()) -> dict[str, float]:
    """Seconds spent in each step on one volume, plus the graph's leaf and loop counts."""
    t0 = time.perf_counter()
    mesh = extract_surface(voxels, surface)
    t1 = time.perf_counter()
    mu = integral_geodesic(mesh, geodesic)
    t2 = time.perf_counter()
    graph = reeb_graph(mesh, mu, reeb)
    t3 = time.perf_counter()
    return {"surface": t1 - t0, "geodesic": t2 - t1, "reeb": t3 - t2, "mu_plus_reeb": t3 - t1,
            "vertices": len(mesh.vertices), "leaves": len(graph.leaves), "loops": graph.loops}


def peer_skeletoniser(name: str) -> Callable[[Voxels], object]:
    """A function skeletonising one volume with the named peer."""
    if name == "kimimaro":
        kimimaro = require("kimimaro", "peers")

        def teasar(voxels: Voxels):
            s = voxels.spacing * 1000.0  # kimimaro works in nm-like physical units; scale is relative
            return kimimaro.skeletonize(voxels.occupancy.astype(np.uint8), anisotropy=(s, s, s), dust_threshold=0,
                                        progress=False, parallel=1, teasar_params={"scale": 1.5, "const": 3 * s})
        return teasar
    if name == "skimage":
        from skimage.morphology import skeletonize

        return lambda voxels: skeletonize(voxels.occupancy)
    raise ValueError(f"unknown peer skeletoniser {name!r}; expected one of {list(PEERS)}")


def run(volumes: dict[float, Iterable[Voxels]], peers: Sequence[str] = ("kimimaro",), repeats: int = 1,
        surface: SurfaceParams = SurfaceParams(), geodesic: GeodesicParams = GeodesicParams(),
        reeb: ReebParams = ReebParams()) -> dict:
    """Per-step median/p90 timings at each voxel size, and the peers' on the same volumes, on one core.

    Parameters
    ----------
    volumes : voxel size (metres) -> the volumes at that size (e.g. the frames of a CMU sequence).
    peers : names from ``PEERS`` to time on the same volumes.
    repeats : runs per volume (the median is over all runs).

    Returns
    -------
    {str(voxel size): {"steps": {step: summary}, "peers": {name: summary}, "ratio": {name: peer / (mu + reeb)},
    "vertices": median mesh vertex count, "leaves": [...], "loops": [...]}}
    """
    out = {}
    with one_core():
        for spacing, vols in volumes.items():
            vols = list(vols)
            steps = [time_steps(v, surface, geodesic, reeb) for v in vols for _ in range(repeats)]
            row = {"steps": {k: summary([s[k] for s in steps]) for k in ("surface", "geodesic", "reeb", "mu_plus_reeb")},
                   "vertices": int(np.median([s["vertices"] for s in steps])),
                   "leaves": [s["leaves"] for s in steps[::repeats]], "loops": [s["loops"] for s in steps[::repeats]],
                   "frames": len(vols), "peers": {}, "ratio": {}}
            for name in peers:
                skeletonise = peer_skeletoniser(name)
                seconds = []
                for v in vols:
                    t = time.perf_counter()
                    skeletonise(v)
                    seconds.append(time.perf_counter() - t)
                row["peers"][name] = summary(seconds)
                row["ratio"][name] = row["peers"][name]["median_ms"] / row["steps"]["mu_plus_reeb"]["median_ms"]
            out[f"{spacing:g}"] = row
    return out


def exact_distances(mesh: Mesh) -> np.ndarray:
    """(V, V) exact polyhedral geodesic distances (MMP algorithm, ``pygeodesic``), metres. O(V^2): small meshes only."""
    geodesic = require("pygeodesic.geodesic", "peers")
    solver = geodesic.PyGeodesicAlgorithmExact(mesh.vertices, mesh.faces.astype(np.int32))
    rows = [solver.geodesicDistances(np.array([i]))[0] for i in range(len(mesh.vertices))]
    dist = np.asarray(rows)
    return (dist + dist.T) / 2


def mu_accuracy(mesh: Mesh, exact: np.ndarray | None = None, base_points: Sequence[int] = (8, 16, 24, 32, 64, 0),
                graphs: Sequence[str] = ("edges", "diagonals"), heat: bool = True) -> list[dict]:
    """How close each method's mu is to the exact all-pairs mu (eq. 1 with every vertex), and what it costs.

    Returns one row per method: {"method", "max_err", "mean_err" (of normalised mu), "ms"}.
    """
    exact = exact_distances(mesh) if exact is None else exact
    reference = normalise(exact @ mesh.vertex_areas)
    rows = []
    for graph in graphs:
        for k in base_points:
            t = time.perf_counter()
            mu = integral_geodesic(mesh, GeodesicParams(base_points=k, graph=graph))
            rows.append(_row(f"dijkstra/{graph}, {k or 'all'} base points", mu, reference, time.perf_counter() - t))
    if heat:
        rows.extend(_heat_rows(mesh, reference, base_points))
    return rows


def _heat_rows(mesh: Mesh, reference: np.ndarray, base_points: Sequence[int]) -> list[dict]:
    """The heat method (Crane et al. 2013, ``potpourri3d``) from every vertex, and from 24 far-spread ones."""
    try:
        import potpourri3d as pp3d
    except ImportError:
        return []
    t = time.perf_counter()
    solver = pp3d.MeshHeatMethodDistanceSolver(mesh.vertices, mesh.faces)
    dist = np.array([solver.compute_distance(i) for i in range(len(mesh.vertices))])
    rows = [_row("heat method, all base points", normalise(dist @ mesh.vertex_areas), reference, time.perf_counter() - t)]
    return rows


def _row(method: str, mu: np.ndarray, reference: np.ndarray, seconds: float) -> dict:
    err = np.abs(mu - reference)
    return {"method": method, "max_err": float(err.max()), "mean_err": float(err.mean()), "ms": 1000.0 * seconds}


def stick_volumes(spacing: float) -> list[Voxels]:
    """Stand-in bodies (the analytic stick figure, arms free and hands on hips) for when no sequence is rendered."""
    from . import shapes

    return [shapes.stick_figure(spacing, hands_on_hips=h)[0] for h in (False, True)]


def sequence_volumes(clip: str, frames: slice, spacing: float) -> list[Voxels]:
    """The voxels of a rendered CMU clip (``reebpose.synth.cached_sequence``) at one voxel size."""
    from .io.sequence import SequenceDir
    from .synth import cached_sequence

    seq = SequenceDir(cached_sequence(clip, frames, voxel_size=spacing))
    return [seq.frame(i).voxels for i in range(len(seq))]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reebpose.bench_reeb", description=__doc__.splitlines()[0])
    parser.add_argument("--clip", help="CMU clip to render and time (needs reebpose.synth); default: stick figures")
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--spacings", type=float, nargs="+", default=[0.02, 0.01])
    parser.add_argument("--peers", nargs="*", default=["kimimaro"], choices=PEERS)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--accuracy", action="store_true", help="also measure mu against exact geodesics (slow: O(V^2))")
    args = parser.parse_args(argv)
    if args.clip:
        volumes = {s: sequence_volumes(args.clip, slice(0, args.frames), s) for s in args.spacings}
    else:
        volumes = {s: stick_volumes(s) for s in args.spacings}
    print(json.dumps(run(volumes, args.peers, args.repeats), indent=1))
    if args.accuracy:
        from . import shapes

        mesh = extract_surface(shapes.stick_figure(0.04)[0], SurfaceParams(mesh_spacing=0.0))
        for row in mu_accuracy(mesh):
            print(f"{row['method']:40s} max {row['max_err']:.4f} mean {row['mean_err']:.4f} {row['ms']:8.1f} ms")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

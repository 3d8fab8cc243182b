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
               reeb: ReebParams = ReebParams(), clock: Callable[[], float] = time.process_time) -> dict[str, float]:
    """Seconds spent in each step on one volume (by ``clock``), plus the graph's leaf and loop counts.

    The default clock is this process's CPU time: on a shared machine wall time counts the neighbours' work too.
    """
    t0 = clock()
    mesh = extract_surface(voxels, surface)
    t1 = clock()
    mu = integral_geodesic(mesh, geodesic)
    t2 = clock()
    graph = reeb_graph(mesh, mu, reeb)
    t3 = clock()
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
    "vertices": median mesh vertex count, "leaves": [...], "loops": [...]}, "load": 1-minute load average}.
    Times are CPU times of this process (``time.process_time``).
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
                    t = time.process_time()
                    skeletonise(v)
                    seconds.append(time.process_time() - t)
                row["peers"][name] = summary(seconds)
                row["ratio"][name] = row["peers"][name]["median_ms"] / row["steps"]["mu_plus_reeb"]["median_ms"]
            out[f"{spacing:g}"] = row
    out["load"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return out


def exact_distances(mesh: Mesh, sources: np.ndarray | None = None) -> np.ndarray:
    """(S, V) exact polyhedral geodesic distances (MMP algorithm, ``pygeodesic``) from ``sources`` (default: all), metres."""
    geodesic = require("pygeodesic.geodesic", "peers")
    solver = geodesic.PyGeodesicAlgorithmExact(mesh.vertices, mesh.faces.astype(np.int32))
    sources = np.arange(len(mesh.vertices)) if sources is None else np.asarray(sources)
    return np.asarray([solver.geodesicDistances(np.array([i]))[0] for i in sources])


def accuracy_sample(mesh: Mesh, count: int = 600, seed: int = 0) -> np.ndarray:
    """Vertices where exact mu is worth computing: random ones plus those of extreme approximate mu.

    The extremes set the normalisation, so the lowest and highest 40 (by a first estimate) are always in.
    """
    if count >= len(mesh.vertices):
        return np.arange(len(mesh.vertices))
    guess = np.argsort(integral_geodesic(mesh))
    rng = np.random.default_rng(seed)
    picked = np.r_[guess[:40], guess[-40:], rng.choice(len(guess), count - 80, replace=False)]
    return np.unique(picked)


def mu_accuracy(mesh: Mesh, sample: np.ndarray | None = None, base_points: Sequence[int] = (8, 16, 24, 32, 64, 0),
                graphs: Sequence[str] = ("edges", "diagonals"), cluster_sizes: Sequence[float] = (0.03, 0.035, 0.04),
                heat: bool = True) -> list[dict]:
    """How close each method's mu is to the exact value of eq. 1 (integral over every vertex), and its CPU cost.

    Exact mu is computed at the ``sample`` vertices (default: all), from exact geodesics to every vertex;
    both are normalised to [0, 1] over the sample. Returns one row per method:
    {"method", "max_err", "mean_err", "ms"}.
    """
    sample = np.arange(len(mesh.vertices)) if sample is None else np.asarray(sample)
    reference = normalise(exact_distances(mesh, sample) @ mesh.vertex_areas)
    rows = []
    for graph in graphs:
        for size in (0.0, *cluster_sizes) if graph == "diagonals" else (0.0,):
            for k in base_points:
                if size and not k:
                    continue
                p = GeodesicParams(base_points=k, graph=graph, cluster_size=size)
                t = time.process_time()
                mu = integral_geodesic(mesh, p)
                name = f"dijkstra/{graph}{f' on {size * 100:g} cm clusters' if size else ''}, {k or 'all'} base points"
                rows.append(_row(name, normalise(mu[sample]), reference, time.process_time() - t))
    if heat:
        rows.extend(_heat_rows(mesh, sample, reference))
    return rows


def _heat_rows(mesh: Mesh, sample: np.ndarray, reference: np.ndarray) -> list[dict]:
    """The heat method (Crane et al. 2013, ``potpourri3d``) from every vertex: the accurate-but-costly option."""
    try:
        import potpourri3d as pp3d
    except ImportError:
        return []
    t = time.process_time()
    solver = pp3d.MeshHeatMethodDistanceSolver(mesh.vertices, mesh.faces)
    mu = sum(solver.compute_distance(i) * a for i, a in enumerate(mesh.vertex_areas))
    return [_row("heat method, all base points", normalise(mu[sample]), reference, time.process_time() - t)]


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


def figure(voxels: Voxels, path: str) -> None:
    """The paper's Fig. 2 / Fig. 10 (middle) for one volume: the surface coloured by mu, the graph over it."""
    from .viz.reeb_plot import plot_reeb

    mesh = extract_surface(voxels)
    mu = integral_geodesic(mesh)
    plot_reeb(mesh, mu, reeb_graph(mesh, mu), path, up=int(np.argmax(np.ptp(mesh.vertices, axis=0))), views=(-90.0, 0.0))


def print_accuracy() -> None:
    """mu vs exact on the stick figure: all-pairs at 4 cm, and at 600 sampled vertices of the 2 cm mesh."""
    from . import shapes

    for spacing, count in ((0.04, 10**9), (0.02, 600)):
        mesh = extract_surface(shapes.stick_figure(spacing)[0], SurfaceParams(mesh_spacing=0.0))
        sample = accuracy_sample(mesh, count)
        print(f"stick figure at {spacing * 100:g} cm: {len(mesh.vertices)} vertices, exact mu at {len(sample)}")
        for row in mu_accuracy(mesh, sample, heat=spacing > 0.03):
            print(f"  {row['method']:50s} max {row['max_err']:.4f} mean {row['mean_err']:.4f} {row['ms']:8.1f} ms")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reebpose.bench_reeb", description=__doc__.splitlines()[0])
    parser.add_argument("--clip", help="CMU clip to render and time (needs reebpose.synth); default: stick figures")
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--spacings", type=float, nargs="+", default=[0.02, 0.01])
    parser.add_argument("--peers", nargs="*", default=["kimimaro"], choices=PEERS)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--voxels", nargs="+", help="voxel files (.npz) to time instead, at their own voxel size")
    parser.add_argument("--accuracy", action="store_true", help="also measure mu against exact geodesics (slow: O(V^2))")
    parser.add_argument("--figure", help="write the mu + Reeb graph picture of the first volume to this PNG")
    args = parser.parse_args(argv)
    if args.voxels:
        from .io.voxels import read_npz

        volumes: dict[float, list[Voxels]] = {}
        for path in args.voxels:
            vox = read_npz(path)
            volumes.setdefault(vox.spacing, []).append(vox)
    elif args.clip:
        volumes = {s: sequence_volumes(args.clip, slice(0, args.frames), s) for s in args.spacings}
    else:
        volumes = {s: stick_volumes(s) for s in args.spacings}
    print(json.dumps(run(volumes, args.peers, args.repeats), indent=1))
    if args.figure:
        figure(next(iter(volumes.values()))[0], args.figure)
    if args.accuracy:
        print_accuracy()
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

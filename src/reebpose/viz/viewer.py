"""The interactive 3-D viewer of an output directory: one self-contained HTML page (three.js).

``reebpose view OUT`` reads ``OUT/poses.json`` (``formats.md``) and, when present, the per-frame
scene files ``OUT/scene/NNNNNN.json`` (format: :mod:`reebpose.viz.scene`), and builds one HTML
page with everything inlined: the vendored three.js bundle (``viz/static``), the viewer script and
the frame data. The page needs no network: open it from disk, or let :func:`serve` hand it out
on 127.0.0.1.

The page draws, per frame: the coarse voxel shell (translucent cubes) and/or the decimated
surface, the Reeb graph (nodes coloured by mu, root and leaves marked), the fitted cylinders
(the person's left warm, right cool), the 15 joints with their bones and, when given, the true
joints (white) with the frame's mean joint error; a slider, play/pause and a status line (status,
coverage, counts; failed frames say why). ``window.reebposeViewer`` exposes ``ready``, ``frame``,
``setFrame(i)``, ``play(on)`` and ``partColour(name)`` for scripted use and tests.
"""

from __future__ import annotations

import base64
import html
import json
import os
import re
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from ..config import ViewerParams
from ..core import JOINT_INDEX, JOINT_NAMES, WORLD_AXES, FrameResult, GroundTruth, axis_name
from ..errors import InputError, ReebposeError
from ..io.poses import read_poses_json
from ..metrics import frame_errors, joint_errors
from ..quality import frame_overlap, is_suspect
from .scene import SceneFrame, graph_record, read_scene_dir

_PLACEHOLDER = re.compile(r"@@(TITLE|CSS|DATA|THREE|VIEWER)@@")


# --- the data the page embeds -------------------------------------------------------------
def viewer_data(out_dir: str | os.PathLike, up: str | None = None, title: str | None = None,
                frames: slice | None = None, truth: GroundTruth | None = None) -> dict:
    """Everything the page draws, as one JSON-able dict.

    Parameters
    ----------
    out_dir : an output directory with ``poses.json`` (and optionally ``scene/``).
    up : the world's up axis ("x", "y" or "z"); None = guessed from the skeleton (pelvis -> head),
        else "z".
    frames : which of poses.json's frames to show (a slice of its list); None = all.
    truth : ground-truth joints, drawn beside the estimate (frame ``index`` -> ``truth.joints[index]``),
        with each frame's mean joint error.

    Returns
    -------
    data : {"title", "fps", "up", "joint_names", "bounds" ([[min xyz], [max xyz]] of everything
        drawn, or None), "frames": [...]}. Per frame: index, status, error, coverage, overlap (the fit's,
        or None) and suspect (``quality.mark_suspect``'s mark in poses.json), joints
        (15 x 3), cylinders, and (from the scene file) voxels {origin, size, count, ijk: packed},
        mesh {lo, step, vertices: packed (uint16 steps from lo), faces: packed}, graph {nodes
        (flat xyz), mu, edges (flat pairs), root, leaves}. "Packed" arrays are
        {"type": "u1" | "u2" | "u4", "b64": little-endian bytes in base64}: 2-3 times smaller
        than JSON numbers and decoded straight into typed arrays by the page. With ``truth``:
        per frame "truth" (15 x 3) and "error_mm" (mean joint error, null for a failed frame).
    """
    out_dir = Path(out_dir)
    if not (out_dir / "poses.json").is_file():
        raise InputError(f"{out_dir / 'poses.json'}: no poses.json here; run 'reebpose estimate INPUT -o OUT' first")
    fps, results = read_poses_json(out_dir / "poses.json")
    results = results[frames] if frames is not None else results
    scenes = read_scene_dir(out_dir)
    shown = [(_frame_data(r, scenes.get(r.index)), scenes.get(r.index)) for r in results]
    frame_list = [f for f, _ in shown]
    if truth is not None:
        for frame in frame_list:
            frame.update(_truth_data(frame, truth))
    up = up or guess_up(frame_list)
    if up not in WORLD_AXES:
        raise InputError(f"up axis must be one of {list(WORLD_AXES)}, got {up!r}")
    return {"title": title or f"reebpose · {out_dir.resolve().name}", "fps": fps, "up": up,
            "joint_names": list(JOINT_NAMES), "bounds": _bounds(shown), "frames": frame_list}


def _frame_data(result: FrameResult, scene: SceneFrame | None) -> dict:
    pose = result.pose if result.ok else None
    if result.ok and scene is not None and scene.pose is not None and (pose is None or not pose.cylinders):
        pose = scene.pose  # poses.json without cylinders: the scene file may have them
    coverage = float(pose.coverage) if pose is not None else float("nan")
    overlap = frame_overlap(result)
    frame = {"index": int(result.index), "status": result.status, "error": result.error,
             "coverage": coverage if np.isfinite(coverage) else None,
             "overlap": overlap if np.isfinite(overlap) else None, "suspect": is_suspect(result),
             "joints": np.round(pose.joints, 4).tolist() if pose is not None else None,
             "cylinders": [{"name": c.name, "start": _flat(c.start), "end": _flat(c.end), "radius": round(float(c.radius), 4)}
                           for c in (pose.cylinders if pose is not None else ())],
             "voxels": None, "mesh": None, "graph": None}
    if scene is not None:
        frame.update(_scene_data(scene))
    return frame


def _scene_data(scene: SceneFrame) -> dict:
    out: dict = {}
    if scene.voxel_ijk is not None:
        out["voxels"] = {"origin": _flat(scene.voxel_origin), "size": scene.voxel_size, "count": len(scene.voxel_ijk),
                         "ijk": pack(scene.voxel_ijk)}
    if scene.mesh is not None and len(scene.mesh.vertices):
        v = scene.mesh.vertices
        lo = v.min(axis=0)
        step = np.maximum(v.max(axis=0) - lo, 1e-9) / 65535.0
        out["mesh"] = {"lo": lo.tolist(), "step": step.tolist(), "vertices": pack(np.round((v - lo) / step), "u2"),
                       "faces": pack(scene.mesh.faces)}
    if scene.graph is not None:
        g = graph_record(scene.graph)
        out["graph"] = {"nodes": _flat(scene.graph.positions), "mu": g["mu"], "edges": np.ravel(g["edges"]).tolist(),
                        "root": g["root"], "leaves": g["leaves"]}
    return out


def _truth_data(frame: dict, truth: GroundTruth) -> dict:
    if not 0 <= frame["index"] < truth.frames:
        return {"truth": None, "error_mm": None}
    true = truth.joints[frame["index"]]
    error = None
    if frame["joints"] is not None:
        error = round(float(frame_errors(joint_errors(np.array([frame["joints"]]), true[None]))[0]) * 1000, 1)
    return {"truth": np.round(true, 4).tolist(), "error_mm": error}


def pack(values: np.ndarray, kind: str | None = None) -> dict:
    """Non-negative integers as {"type": "u1"|"u2"|"u4", "b64": little-endian base64}, the smallest type that fits."""
    arr = np.asarray(values).ravel()
    top = int(arr.max()) if arr.size else 0
    kind = kind or ("u1" if top < 2**8 else "u2" if top < 2**16 else "u4")
    data = np.ascontiguousarray(arr, dtype="<" + kind).tobytes()
    return {"type": kind, "b64": base64.b64encode(data).decode("ascii")}


def unpack(packed: dict) -> np.ndarray:
    """The inverse of :func:`pack`: a flat integer array."""
    return np.frombuffer(base64.b64decode(packed["b64"]), dtype="<" + packed["type"])


def _bounds(shown: list[tuple[dict, SceneFrame | None]]) -> list[list[float]] | None:
    """[[min xyz], [max xyz]] over the joints, cylinder ends, voxel centres and surfaces shown."""
    parts = []
    for frame, scene in shown:
        parts += [np.reshape(frame[key], (-1, 3)) for key in ("joints", "truth") if frame.get(key)]
        parts += [np.array([c["start"], c["end"]]) for c in frame["cylinders"]]
        if scene is not None and scene.voxel_ijk is not None and len(scene.voxel_ijk):
            parts.append(scene.voxel_points)
        if scene is not None and scene.mesh is not None and len(scene.mesh.vertices):
            parts.append(scene.mesh.vertices)
    if not parts:
        return None
    points = np.concatenate(parts)
    return [_flat(points.min(axis=0)), _flat(points.max(axis=0))]


def _flat(values) -> list[float]:
    return np.round(np.asarray(values, dtype=float).ravel(), 4).tolist()


def guess_up(frames: list[dict]) -> str:
    """The axis along which the head is above the pelvis on average, either way ("z", "-y", ...; "z" when no frame has
    joints)."""
    pelvis, head = JOINT_INDEX["pelvis"], JOINT_INDEX["head"]
    rises = [np.subtract(f["joints"][head], f["joints"][pelvis]) for f in frames if f.get("joints")]
    if not rises:
        return "z"
    return axis_name(np.mean(rises, axis=0))


# --- the page -----------------------------------------------------------------------------
@cache
def static_text(name: str) -> str:
    """A file of ``reebpose/viz/static`` (the vendored three.js bundle, the viewer's own code)."""
    return resources.files("reebpose.viz").joinpath("static", name).read_text(encoding="utf-8")


def viewer_html(data: dict) -> str:
    """The self-contained page for ``data`` (from :func:`viewer_data`)."""
    # "<" escaped as \\u003c keeps "</script>" and "<!--" in strings from ending the data block
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    parts = {
        "TITLE": html.escape(str(data.get("title", "reebpose"))),
        "CSS": static_text("viewer.css"),
        "DATA": blob,
        "THREE": static_text("three-bundle.min.js"),
        "VIEWER": static_text("viewer.js"),
    }
    # one pass: inserted text is never searched for placeholders again
    return _PLACEHOLDER.sub(lambda m: parts[m.group(1)], static_text("viewer.html"))


def export_html(out_dir: str | os.PathLike, path: str | os.PathLike | None = None, up: str | None = None,
                frames: slice | None = None, truth: GroundTruth | None = None) -> Path:
    """Write the viewer of ``out_dir`` to ``path`` (default ``OUT/viewer.html``) and return the path."""
    target = Path(path) if path is not None else Path(out_dir) / "viewer.html"
    text = viewer_html(viewer_data(out_dir, up=up, frames=frames, truth=truth))
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(target.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, target)
    return target


# --- serving ------------------------------------------------------------------------------
def make_server(out_dir: str | os.PathLike, port: int = 0, up: str | None = None, frames: slice | None = None,
                truth: GroundTruth | None = None):
    """A threaded HTTP server on 127.0.0.1 whose "/" is the viewer of ``out_dir``, rebuilt on each request.

    Rebuilding per request means a reload shows frames written since. ``port`` 0 = any free port;
    the bound port is ``server.server_address[1]``. Call ``serve_forever()`` and ``server_close()``.
    """
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    options = {"up": up, "frames": frames, "truth": truth}
    viewer_data(out_dir, **options)  # fail now, with the reason, rather than on the first request
    folder = Path(out_dir)

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 - the http.server API
            if self.path.split("?")[0] not in ("/", "/index.html", "/viewer.html"):
                self.send_error(404, "only / is served: the viewer page")
                return
            try:
                body = viewer_html(viewer_data(folder, **options)).encode("utf-8")
            except ReebposeError as exc:
                self.send_error(500, str(exc)[:200])
                return
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format: str, *args) -> None:  # quiet: one line per page load is noise
            pass

    try:
        server = ThreadingHTTPServer(("127.0.0.1", int(port)), Handler)
    except OSError as exc:
        raise InputError(f"cannot serve on 127.0.0.1:{port}: {exc.strerror or exc}; pick another --port (0 = any free port)") from exc
    server.daemon_threads = True
    return server


def serve(out_dir: str | os.PathLike, port: int = ViewerParams().port, open_browser: bool = True, up: str | None = None,
          frames: slice | None = None, truth: GroundTruth | None = None) -> None:
    """Serve the viewer on http://127.0.0.1:PORT/ until Ctrl-C (optionally opening the system browser)."""
    server = make_server(out_dir, port=port, up=up, frames=frames, truth=truth)
    url = f"http://127.0.0.1:{server.server_address[1]}/"
    print(f"reebpose view: serving {Path(out_dir)} at {url} (Ctrl-C stops)", flush=True)
    if open_browser:
        import webbrowser

        webbrowser.open(url)
    _stop_on_signals()
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("reebpose view: stopped", flush=True)
    finally:
        server.server_close()


def _stop_on_signals() -> None:
    """Ctrl-C (SIGINT) and SIGTERM stop the server cleanly, even when the shell started us with SIGINT
    ignored (a background job: Python then installs no KeyboardInterrupt handler of its own)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def stop(signum, frame):
        raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, stop)

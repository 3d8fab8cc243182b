"""The output directory of a run: one small file per finished frame, and the poses assembled from them.

``OUT/frames/NNNNNN.json`` holds one frame record, written atomically as soon
as the frame is done, so a crash never leaves half a file and ``--resume``
knows exactly what is left. ``OUT/run.json`` says which sequence the frames
belong to, so a resume never mixes two inputs. ``poses.json``, ``poses.csv``
and ``poses.bvh`` are assembled from the frame files, at the end or at any
time during the run.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from pathlib import Path

from ..config import BvhParams, SequenceParams
from ..core import WORLD_AXES, FrameResult, SequenceInfo
from ..errors import EstimationError, FormatError, InputError, ReebposeError
from ..health import health_warnings
from ..io.atomic import atomic_write_text
from ..io.bvh_export import mark_filled, write_poses_bvh
from ..io.poses import frame_record, result_from_record, write_poses_csv, write_poses_json
from ..io.sequence import read_sequence_info
from ..quality import is_suspect, mark_suspect
from ..relabel import linked_step, naming_of, relabel_sides
from ..smooth import smooth_results

MANIFEST = "run.json"


class FrameStore:
    """The per-frame files of one output directory."""

    def __init__(self, out_dir: str | Path) -> None:
        self.out_dir = Path(out_dir)
        self.frames_dir = self.out_dir / "frames"

    def path(self, index: int) -> Path:
        return self.frames_dir / f"{index:06d}.json"

    def start(self, source: str, frames: int, resume: bool, up: str | None = None) -> None:
        """Prepare the directory; on resume, check it holds frames of this same sequence. ``up``: the world's up axis
        the run found or was told where sequence.json gives none (poses.bvh is written with it)."""
        self.frames_dir.mkdir(parents=True, exist_ok=True)
        manifest = {"source": source, "frames": frames, **({"up": up} if up else {})}
        old = self.manifest()
        if resume and old is not None and {k: old.get(k) for k in ("source", "frames")} != {"source": source, "frames": frames}:
            raise InputError(f"{self.out_dir}: cannot resume: it holds a run of {old.get('source')!r} "
                             f"({old.get('frames')} frames), not of {source!r} ({frames} frames)")
        if not resume:
            for stale in self.frames_dir.glob("[0-9]*.json"):
                stale.unlink()
        atomic_write_text(self.out_dir / MANIFEST, json.dumps(manifest, indent=1))

    def run_up(self, info: SequenceInfo | None = None) -> str | None:
        """The run's world up (``core.WORLD_AXES``): sequence.json's (``info``, when the caller has read it), else the one
        the run found or was told (run.json), else, with no ``info``, its source's sequence.json's when that can be
        read; None if none says."""
        if info is not None and info.up:
            return info.up
        manifest = self.manifest() or {}  # read only when sequence.json's says nothing
        if manifest.get("up") in WORLD_AXES:
            return manifest["up"]
        if info is not None:  # the caller's sequence.json is the source's: nothing more to read
            return None
        try:
            return read_sequence_info(Path(manifest["source"]) / "sequence.json").up
        except (KeyError, TypeError, ReebposeError):
            return None

    def manifest(self) -> dict | None:
        try:
            return json.loads((self.out_dir / MANIFEST).read_text())
        except (OSError, ValueError):
            return None

    def write(self, result: FrameResult) -> None:
        atomic_write_text(self.path(result.index), json.dumps(frame_record(result), separators=(",", ":")))

    def read(self, index: int) -> FrameResult | None:
        """The frame's stored result, or None when it has none (yet)."""
        try:
            return result_from_record(json.loads(self.path(index).read_text()))
        except FileNotFoundError:
            return None
        except (OSError, ValueError, FormatError):
            return None  # unreadable: treated as not done, so a resume runs it again

    def done(self, indices: Iterable[int]) -> set[int]:
        """The frames already estimated successfully (failed ones are tried again on resume)."""
        found = set()
        for index in indices:
            result = self.read(index) if self.path(index).exists() else None
            if result is not None and result.ok:
                found.add(index)
        return found

    def collect(self, indices: Sequence[int]) -> list[FrameResult]:
        """One result per frame, in order; a frame with no file yet is failed as not estimated."""
        results = []
        for index in indices:
            result = self.read(index)
            if result is None:
                result = FrameResult(index=index, status="failed", error="not estimated: the run stopped before this frame")
            results.append(result)
        return results

    def assemble(self, indices: Sequence[int], info: SequenceInfo, bvh: BvhParams = BvhParams(),
                 sequence: SequenceParams = SequenceParams()) -> tuple[list[Path], list[str]]:
        """Write poses.bvh, poses.json and poses.csv from the frame files; return (written, notes).

        poses.bvh fills a failed frame with the nearest good pose; poses.json marks those
        frames (``bvh_filled_from``). With no good frame at all there is no poses.bvh, and a note says why.
        poses.json also marks the frames whose fit overlaps the voxels least (``quality.mark_suspect``
        with ``sequence.suspect_drop``), and a note names them; with ``sequence.relabel_sides`` the frames'
        left/right names are made to agree with the frames around them (``relabel.relabel_sides``: the
        frame files keep the fit's names, poses.* the sequence's), and a note names the renamed frames; with
        ``sequence.smooth_hz`` the joints of poses.* are low-pass filtered over the frames (``smooth.smooth_results``;
        the frame files keep the fit's).
        """
        up = self.run_up(info)  # sequence.json's, else the run's own (start)
        results = mark_suspect(self.collect(indices), sequence.suspect_drop)
        written, notes = [], []
        for where, text in health_warnings(results).values():
            notes.append(f"{_frames(where)}: {text} (\"health\" in poses.json): {_shown(where)}")
        suspect = [r.index for r in results if is_suspect(r)]
        if suspect:
            notes.append(f"{_frames(suspect)} marked suspect in poses.json (the fit overlaps the voxels "
                         f"over {sequence.suspect_drop:g} less than the sequence's median): {_shown(suspect)}")
        if sequence.relabel_sides:
            step = linked_step(info.fps, sequence.relabel_max_gap)
            results = relabel_sides(results, sequence.relabel_margin, sequence.relabel_others, step)
            if step == 0 and len(results) > 1:
                notes.append(f"left/right names not compared from frame to frame: at {info.fps:g} fps the frames lie over "
                             f"{sequence.relabel_max_gap:g} s apart (--relabel-max-gap)")
            renamed = [r.index for r in results if naming_of(r)]
            if renamed:
                notes.append(f"{_frames(renamed)} renamed left <-> right to agree with the frames around "
                             f"(\"relabelled\" in poses.json): {_shown(renamed)}")
        if sequence.smooth_hz > 0:
            results = smooth_results(results, info.fps, sequence)
            interpolated = [r.index for r in results if r.pose is not None and r.pose.extras.get("interpolated")]
            if interpolated:
                notes.append(f"{_frames(interpolated)} taken for misfits, their joints interpolated from the frames around "
                             f"(over {sequence.smooth_outlier:g} m from the filtered trajectory; \"interpolated\" in poses.json): "
                             f"{_shown(interpolated)}")
            if sequence.smooth_hz >= info.fps / 2:
                notes.append(f"joints not low-pass filtered: the cut-off {sequence.smooth_hz:g} Hz is not under half the "
                             f"sequence's {info.fps:g} fps (--smooth-hz)")
        try:
            export = write_poses_bvh(results, self.out_dir / "poses.bvh", info.fps, world_up=up, params=bvh)
        except EstimationError as exc:
            (self.out_dir / "poses.bvh").unlink(missing_ok=True)  # never leave an older run's file beside new poses
            notes.append(f"poses.bvh not written: {exc}")
        else:
            results = mark_filled(results, export.filled)
            written.append(export.path)
        write_poses_json(results, self.out_dir / "poses.json", info.fps)
        write_poses_csv(results, self.out_dir / "poses.csv")
        return [self.out_dir / "poses.json", self.out_dir / "poses.csv", *written], notes


def _frames(indices: Sequence[int]) -> str:
    return f"{len(indices)} frame{'s' if len(indices) != 1 else ''}"


def _shown(indices: Sequence[int]) -> str:
    """The first 20 frame indices, comma-separated."""
    return ", ".join(map(str, indices[:20])) + (", ..." if len(indices) > 20 else "")

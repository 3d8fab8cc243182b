"""Shared pytest fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest


# --- synth: realistic sequences (anny body + CMU mocap), rendered once into $REEBPOSE_CACHE ----------
@pytest.fixture(scope="session")
def synth_sequence():
    """Factory: ``synth_sequence(clip="cmu_05_06", frames=slice(0, 30), body="default", **synth_params) -> Path``.

    A sequence directory (formats.md) of a shared CMU clip resampled to 30 fps, rendered
    on the anny body (``body``: "default" 1.63 m, or "tall_heavy" 1.85 m) by 8 cameras at
    640x480, voxels at 1 cm; cached under $REEBPOSE_CACHE (default ~/.cache/reebpose), so
    only the first run pays (about 2 s a frame, plus a one-off minute to build anny).
    Skips the test when the anny/torch extra is not installed.
    """
    pytest.importorskip("torch")
    pytest.importorskip("anny")
    from reebpose.synth import cached_sequence

    def make(clip: str = "cmu_05_06", frames: slice = slice(0, 30), body: str = "default", **params) -> Path:
        return cached_sequence(clip, frames, body=body, **params)

    return make


@pytest.fixture(scope="session")
def cmu_sequence(synth_sequence) -> Path:
    """30 consecutive frames (1 s at 30 fps) of cmu_05_06 (modern dance, cartwheel-like start) on the default body.

    Holds sequence.json, cameras.json, silhouettes/cam0..cam7/, voxels/ (carved, once
    reebpose.hull is merged), ground_truth.json (15 joints + "tip_names"/"tips"),
    meshes/NNNNNN.ply (the posed body), body_voxels/NNNNNN.npz (its exact voxels on the
    carving grid), synth.json and contact_sheet.png.
    """
    return synth_sequence("cmu_05_06", slice(0, 30))

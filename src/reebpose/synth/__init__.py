"""Realistic test data: the anny body posed by motion capture, seen by a virtual camera studio."""

from .sequence import cached_sequence, render_sequence, sample_dir

__all__ = ["cached_sequence", "render_sequence", "sample_dir"]

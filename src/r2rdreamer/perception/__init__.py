"""Perception for real data: object segmentation and tracking (``given``, ``flow``, ``sam2``)."""

from __future__ import annotations

from r2rdreamer.core.errors import InputError
from r2rdreamer.perception.base import ObjectPrompt, Segmenter, SegmentFrame, Session

BACKENDS = ("flow", "given", "sam2")


def make_segmenter(name: str, **options) -> Segmenter:
    """The backend called ``name`` (``options`` are its constructor's keyword arguments)."""
    if name == "flow":
        from r2rdreamer.perception.flow import FlowSegmenter

        return FlowSegmenter(**options)
    if name == "given":
        from r2rdreamer.perception.given import GivenSegmenter

        return GivenSegmenter()
    if name == "sam2":
        from r2rdreamer.perception.sam2 import Sam2Segmenter

        return Sam2Segmenter(**options)
    raise InputError(f"unknown segmentation backend {name!r} ({', '.join(BACKENDS)})", "--backend")


__all__ = ["BACKENDS", "ObjectPrompt", "SegmentFrame", "Segmenter", "Session", "make_segmenter"]

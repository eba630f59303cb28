"""The run config of ``r2rdreamer augment`` / ``plan``: one typed dataclass per stage, mirrored
to a YAML / JSON file (``r2rdreamer config --dump`` prints the defaults with comments)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from r2rdreamer.core.mapping import from_mapping, to_mapping
from r2rdreamer.editing.config import EditConfig
from r2rdreamer.core.errors import input_context
from r2rdreamer.io.metadata import load_structured_file
from r2rdreamer.projection.render import ProjectionConfig


@dataclass(frozen=True)
class OutputConfig:
    """Attributes:
        size: ``[width, height]`` of the augmented video (null = the source camera's).
        save_control: also write the control video and the hole mask as camera streams
            ``<camera>_control`` and ``<camera>_holes``.
        previews: how many augmented episodes per run get a side-by-side preview video.
        format: ``lerobot`` (v3.0, default), ``lerobot-v2.1`` (the layout openpi and GR00T
            read; the control episodes stay v3.0) or ``hdf5`` (robomimic-style) for the dataset.
        crf: the LeRobot RGB videos' quality (AV1 CRF 0-63, lower is better and larger; null:
            lerobot's default, 30). The size / PSNR trade-off is in docs/augment.md.
    """

    size: tuple[int, int] | None = None
    save_control: bool = False
    previews: int = 3
    format: str = "lerobot"
    crf: int | None = None

    def __post_init__(self) -> None:
        if self.crf is not None and not 0 <= self.crf <= 63:
            raise ValueError(f"crf must be in 0..63 (AV1) or null, got {self.crf}")
        if self.format not in ("lerobot", "lerobot-v2.1", "hdf5"):
            raise ValueError(f"format must be 'lerobot', 'lerobot-v2.1' or 'hdf5', got {self.format!r}")
        if self.size is not None and min(self.size) <= 0:
            raise ValueError(f"size must be positive, got {list(self.size)}")
        if self.previews < 0:
            raise ValueError("previews must be >= 0")


@dataclass(frozen=True)
class WanConfig:
    """Attributes:
        checkpoint: the learned model's checkpoint folder (``--completion-checkpoint``).
        steps, shift: Euler sampling steps and Wan's timestep shift (1 = uniform).
        chunk: frames per generated chunk (``1 + 4k``; null = the preset's clip length).
        color_match: match each chunk's colours to the first chunk's.
        device: ``auto`` (CUDA when present), ``cpu`` or ``cuda``.
        background: give the model the fused static background as control pixels (unknown
            environment pixels where the background is known), as the classical backend
            fills them; the model generates the rest.
        size: ``[width, height]`` the model generates at; null = the size its checkpoint was
            trained at (``trained_size`` in checkpoint.json), or the output video's for a
            checkpoint that records none. Control frames are scaled down to it, generated frames
            back up, and composition keeps every known pixel at the output resolution.
    """

    checkpoint: str | None = None
    steps: int = 20
    shift: float = 1.0
    chunk: int | None = None
    color_match: bool = True
    device: str = "auto"
    background: bool = True
    size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.size is not None and (len(self.size) != 2 or min(self.size) <= 0):
            raise ValueError(f"size must be [width, height], both positive, got {list(self.size)}")
        if self.steps < 1 or self.shift <= 0:
            raise ValueError("steps must be >= 1 and shift > 0")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"device must be auto, cpu or cuda, got {self.device!r}")


@dataclass(frozen=True)
class CompletionConfig:
    """Attributes:
        feather: blend width at the hole edge (px).
        inpaint_radius, max_age: the classical backend's inpainting neighbourhood (px) and how
            many frames a last-seen colour stays usable.
        wan: the learned backend's checkpoint and sampler.
    """

    feather: int = 2
    inpaint_radius: int = 3
    max_age: int = 30
    wan: WanConfig = field(default_factory=WanConfig)


@dataclass(frozen=True)
class RunConfig:
    """Attributes:
        prepare_stride: every how many source frames the background-fusion / arm-colour pass reads.
        camera: the source camera to edit (null = the episode's first).
        fuse_background: fuse the static background over the source frames (what the arm and the
            moved objects hid), for projection and completion. False renders each frame's own
            environment only: an ablation.
    """

    prepare_stride: int = 2
    camera: str | None = None
    fuse_background: bool = True
    output: OutputConfig = field(default_factory=OutputConfig)
    editing: EditConfig = field(default_factory=EditConfig)
    projection: ProjectionConfig = field(default_factory=ProjectionConfig)
    completion: CompletionConfig = field(default_factory=CompletionConfig)

    def digest(self) -> str:
        """Short hash of every setting (provenance: which config made an episode)."""
        return hashlib.sha256(json.dumps(to_mapping(self), sort_keys=True).encode()).hexdigest()[:16]


def load_run_config(path: Path | None) -> RunConfig:
    """The run config in ``path`` (YAML / JSON; missing keys keep their defaults)."""
    if path is None:
        return RunConfig()
    data = load_structured_file(path)
    with input_context(path):
        return from_mapping(RunConfig, data, "")


SECTION_NOTES = {
    "output": "what is written: video size, control/hole streams, previews, dataset format",
    "editing": "co-editing: parse thresholds, transform ranges per object, feasibility, motion, variation "
               "(docs/editing.md)",
    "projection": "occlusion-aware projection (CamVis radius, backside proxy offset, ...)",
    "completion": "composition, the classical backend, the learned (wan) backend's checkpoint and sampler",
}


def dump_run_config(config: RunConfig = RunConfig()) -> str:
    """The config as YAML, each section preceded by a comment saying what it holds."""
    data = to_mapping(config)
    lines = ["# r2rdreamer run config (r2rdreamer augment --config FILE); every key is optional."]
    for key, value in data.items():
        if key in SECTION_NOTES:
            lines.append(f"\n# {SECTION_NOTES[key]}")
        if isinstance(value, dict):
            lines.append(yaml.safe_dump({key: value}, sort_keys=False, default_flow_style=None).rstrip())
        else:  # a scalar would come out as a flow mapping of its own
            lines.append(f"{key}: {json.dumps(value)}")
    return "\n".join(lines) + "\n"

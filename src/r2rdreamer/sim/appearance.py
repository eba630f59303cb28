"""Appearance the pipeline's arm model does not have (``sim record --appearance``).

The pipeline rebuilds the arm from its URDF meshes and colours it from the source video; the
simulator renders the same meshes. A real arm is painted differently from its URDF, carries
cables and tape, and the room's light changes while a demo is recorded. ``Appearance``
repaints the arm's visual geoms and swings the lights' intensity smoothly over the episode.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from r2rdreamer.core.mapping import from_mapping


@dataclass(frozen=True)
class Appearance:
    """Attributes:
        arm_rgba: the colour every visual geom of the arm is rendered with (0..1).
        light_drift: the relative swing of every light's intensity (0.3: between 0.7x and 1.3x).
        light_periods: full swings of the light over one episode.
    """

    arm_rgba: tuple[float, float, float, float] = (0.22, 0.24, 0.28, 1.0)
    light_drift: float = 0.3
    light_periods: float = 1.0

    def __post_init__(self) -> None:
        if len(self.arm_rgba) != 4 or not all(0 <= c <= 1 for c in self.arm_rgba) or not 0 <= self.light_drift < 1:
            raise ValueError("arm_rgba: four values in [0, 1]; light_drift in [0, 1)")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Any, where: str = "appearance") -> "Appearance":
        """From ``to_dict``'s mapping; a damaged one raises ``InputError`` naming ``where``'s field."""
        return from_mapping(cls, data, where)

    def light_scale(self, t: int, num_frames: int, phase: float) -> float:
        """The lights' intensity factor at frame ``t`` of ``num_frames``."""
        return 1.0 + self.light_drift * float(np.sin(2 * np.pi * self.light_periods * t / max(1, num_frames) + phase))


class Lighting:
    """Scales a compiled model's light and headlight colours about their built values."""

    def __init__(self, model) -> None:
        self.model = model
        self.diffuse = model.light_diffuse.copy()
        self.ambient = model.light_ambient.copy()
        self.head_diffuse = np.array(model.vis.headlight.diffuse)
        self.head_ambient = np.array(model.vis.headlight.ambient)

    def scale(self, factor: float) -> None:
        m = self.model
        m.light_diffuse[:] = np.clip(self.diffuse * factor, 0, 1)
        m.light_ambient[:] = np.clip(self.ambient * factor, 0, 1)
        m.vis.headlight.diffuse = np.clip(self.head_diffuse * factor, 0, 1)
        m.vis.headlight.ambient = np.clip(self.head_ambient * factor, 0, 1)


def repaint_arm(world, rgba) -> int:
    """Render every visual geom of the arm (group 2, a ``panda_*`` body) in ``rgba``; returns how many."""
    m = world.model
    geoms = [g for g in range(m.ngeom) if m.geom_group[g] == 2 and int(m.geom_bodyid[g]) in world.robot_bodies]
    m.geom_rgba[geoms] = rgba
    m.geom_matid[geoms] = -1
    return len(geoms)


@contextmanager
def drifting_light(model, look: Appearance, num_frames: int, phase: float) -> Iterator[Callable[[int], None]]:
    """The per-frame light setter ``t -> None`` of an episode of ``num_frames`` recorded under
    ``look`` (with its drift's ``phase``); the model's lights are restored on exit."""
    lighting = Lighting(model)
    try:
        yield lambda t: lighting.scale(look.light_scale(t, num_frames, phase))
    finally:
        lighting.scale(1.0)

"""The paper's tabletop tasks (appendix A), by name."""

from __future__ import annotations

from r2rdreamer.core.errors import InputError
from r2rdreamer.sim.tasks.base import Task
from r2rdreamer.sim.tasks.build_bridge import BuildBridge
from r2rdreamer.sim.tasks.cover_object import CoverObject
from r2rdreamer.sim.tasks.hang_cup import HangCup
from r2rdreamer.sim.tasks.pot_food import PotFood

TASKS: dict[str, type[Task]] = {"pot_food": PotFood, "hang_cup": HangCup, "build_bridge": BuildBridge,
                                 "cover_object": CoverObject}


def make_task(name: str) -> Task:
    if name not in TASKS:
        raise InputError(f"unknown task {name!r}; expected one of {sorted(TASKS)}", "--task")
    return TASKS[name]()


def revision_tag(name: str) -> str:
    """The task's name with its revision when above 1 (``build_bridge_r3``): what the datasets,
    runs and encoders of one revision are kept under, so a changed task never reuses them."""
    revision = make_task(name).revision
    return name if revision == 1 else f"{name}_r{revision}"

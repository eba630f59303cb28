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

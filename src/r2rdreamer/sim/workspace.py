"""A task's workspace as co-editing placement regions: "put the objects anywhere the evaluation
may put them" (the Table 1 setting).

Each object's region is its workspace (``SimObject.workspace``, world frame, where the
evaluation places it), grown by a small margin: its x / y box bounds where the object's centre
lands, and its yaw range, absolute in the simulator, is turned into the range of turns
relative to the object's pose in the source demo (a point cloud has no absolute heading).
Metres, radians.

Objects that look alike (``Task.look_alikes``) keep the order along world y they have in the
source demo (``look_alike_order``): the source's motion moves a particular one of them, and
only their positions tell the policy which.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from r2rdreamer.editing.config import EditConfig, OrderRule, PlacementRegion
from r2rdreamer.sim.tasks.base import Task, yaw_of


MARGIN_M = 0.03  # the region bounds the centre of the visible points, a few cm off the body origin
MARGIN_RAD = 0.05


def workspace_regions(task: Task, source_poses: dict[str, np.ndarray], margin: float = MARGIN_M,
                      yaw_margin: float = MARGIN_RAD) -> dict[str, PlacementRegion]:
    """Object name -> its placement region for a source demo whose initial object poses are
    ``source_poses`` (``{name: T_world_obj}``): the workspace grown by ``margin`` metres and
    ``yaw_margin`` radians. A region bounds where the centre of an object's visible points
    lands, which lies a few centimetres from its body origin (towards the camera); the margin
    lets the body origins of the placements span the whole workspace. An object whose
    workspace has no yaw range (a sphere) gets none."""
    out = {}
    for obj in task.objects:
        ws, yaw = obj.workspace, yaw_of(source_poses[obj.name])
        turn = yaw_margin if ws.yaw[1] > ws.yaw[0] else 0.0
        out[obj.name] = PlacementRegion((ws.x[0] - margin, ws.x[1] + margin), (ws.y[0] - margin, ws.y[1] + margin),
                                        (ws.yaw[0] - yaw - turn, ws.yaw[1] - yaw + turn))
    return out


def look_alike_order(task: Task, source_poses: dict[str, np.ndarray]) -> tuple[OrderRule, ...]:
    """For each look-alike group, rules that keep its members in the order along world y that
    ``source_poses`` (``{name: T_world_obj}``) gives them (neighbours in that order)."""
    rules = []
    for names in task.look_alikes():
        ranked = sorted(names, key=lambda n: float(source_poses[n][1, 3]))
        rules += [OrderRule(a, b, "y") for a, b in zip(ranked, ranked[1:])]
    return tuple(rules)


def workspace_config(config: EditConfig, task: Task, source_poses: dict[str, np.ndarray]) -> EditConfig:
    """``config`` with the task's workspace as every object's placement region, and its
    look-alike objects kept in their source order (``look_alike_order``)."""
    sampling = dataclasses.replace(config.sampling, regions=workspace_regions(task, source_poses),
                                   order=look_alike_order(task, source_poses))
    return dataclasses.replace(config, sampling=sampling)

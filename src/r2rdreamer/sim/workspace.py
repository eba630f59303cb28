"""A task's workspace as co-editing placement regions: "put the objects anywhere the evaluation
may put them" (the Table 1 setting).

Each object's region is its evaluation region (``SimObject.workspace``, world frame): its x / y
box bounds where the object's centre lands, and its yaw range, absolute in the simulator, is
turned into the range of turns relative to the object's pose in the source demo (a point
cloud has no absolute heading). Metres, radians.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from r2rdreamer.editing.config import EditConfig, PlacementRegion
from r2rdreamer.sim.tasks.base import Task, yaw_of


def workspace_regions(task: Task, source_poses: dict[str, np.ndarray]) -> dict[str, PlacementRegion]:
    """Object name -> its placement region for a source demo whose initial object poses are
    ``source_poses`` (``{name: T_world_obj}``)."""
    out = {}
    for obj in task.objects:
        ws, yaw = obj.workspace, yaw_of(source_poses[obj.name])
        out[obj.name] = PlacementRegion(tuple(ws.x), tuple(ws.y), (ws.yaw[0] - yaw, ws.yaw[1] - yaw))
    return out


def workspace_config(config: EditConfig, task: Task, source_poses: dict[str, np.ndarray]) -> EditConfig:
    """``config`` with the task's workspace as every object's placement region."""
    sampling = dataclasses.replace(config.sampling, regions=workspace_regions(task, source_poses))
    return dataclasses.replace(config, sampling=sampling)

"""Plan many co-edits of one source demo, in one process or several.

Each plan is a function of ``(seed, source_index, augment_index)`` and the config, so the list
is bit-identical for any number of workers; workers receive the ``EditSource`` (plain arrays)
once and rebuild the arm's model from its URDF (``RobotModel`` pickles as path + settings).
"""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor

from r2rdreamer.editing.config import EditConfig
from r2rdreamer.editing.plan import EditPlan
from r2rdreamer.editing.sampling import PlanFailure, Planner
from r2rdreamer.editing.source import EditSource
from r2rdreamer.utils.parallel import one_thread_per_worker, single_threaded
from r2rdreamer.robot.model import RobotModel
from r2rdreamer.scene.source import SourceScene

_worker: Planner | None = None


def _init(source: EditSource, robot: RobotModel, config: EditConfig) -> None:
    global _worker
    single_threaded()
    _worker = Planner(source, robot, config)


def _plan(args: tuple[int, int, int]) -> EditPlan | PlanFailure:
    assert _worker is not None
    return _worker.plan(*args)


def plan_many(source: EditSource, robot: RobotModel, config: EditConfig, seed: int, source_index: int,
              num: int, workers: int = 1) -> list[EditPlan | PlanFailure]:
    """Plans ``augment_index = 0..num-1`` of one source, in order."""
    jobs = [(seed, source_index, i) for i in range(num)]
    if workers <= 1 or num <= 1:
        planner = Planner(source, robot, config)
        return [planner.plan(*job) for job in jobs]
    ctx = mp.get_context("spawn")  # no forked copies of threaded libraries
    init = (source, robot, config)  # the model pickles as its URDF path and settings
    with one_thread_per_worker(), ProcessPoolExecutor(min(workers, num), mp_context=ctx, initializer=_init,
                                                      initargs=init) as pool:
        return list(pool.map(_plan, jobs))


def plan_source(scene: SourceScene, config: EditConfig, seed: int, source_index: int, num: int,
                workers: int = 1) -> tuple[list[EditPlan | PlanFailure], EditSource]:
    """Gather ``scene``'s editing data and plan ``num`` co-edits of it."""
    source = EditSource.from_scene(scene, config)
    return plan_many(source, scene.robot, config, seed, source_index, num, workers), source

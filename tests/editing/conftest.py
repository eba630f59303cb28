"""Recorded sim sources shared by the co-editing tests."""

import numpy as np
import pytest

from r2rdreamer.editing.source import EditSource
from r2rdreamer.robot.model import robot_model
from r2rdreamer.scene.source import SourceScene
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.record import record_demo
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS


@pytest.fixture(scope="session")
def pot_food():
    """A pot_food source (seed 0, 160x120): its prepared scene, editing data and object poses."""
    task = make_task("pot_food")
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], (160, 120))
    poses = task.sample_poses(np.random.default_rng(0))
    rec = record_demo(env, poses, "e", seed=0)
    robot = robot_model(rec.episode.robot.description)
    scene = SourceScene(rec.episode, robot).prepare(stride=4)
    yield scene, EditSource.from_scene(scene), poses
    rec.store.close()
    env.close()

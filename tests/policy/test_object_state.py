"""The object-state input of ``policy train`` / ``policy eval`` (``PolicyTrainConfig.object_state``)
and the policy without images (``images: false``)."""

import json

import numpy as np
import pytest
import torch

from _helpers import refused
from r2rdreamer.core.errors import InputError
from r2rdreamer.io import open_dataset
from r2rdreamer.policy.actions import PolicyActions
from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.object_state import OBJECT_STATE_KEY, episode_object_states, object_state
from r2rdreamer.policy.train import train_policy
from r2rdreamer.sim.coverage import dataset_placements
from r2rdreamer.sim.tasks import make_task

SMALL = {"down_dims": [16, 32, 64]}


def pose(x: float, y: float, yaw: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    T[:3, 3] = [x, y, 0.05]
    return T


def test_the_state_is_x_y_cos_sin_per_object_with_look_alikes_by_y():
    task = make_task("build_bridge")  # white_box_a and white_box_b look alike
    names = [o.name for o in task.objects]
    poses = {"white_box_a": pose(0.5, 0.2, 0.3), "white_box_b": pose(0.4, -0.1, -1.0), "black_box": pose(0.6, 0.0, 2.0)}
    state = object_state(task, poses).reshape(len(names), 4)
    row = dict(zip(names, state))
    assert np.allclose(row["white_box_a"], [0.4, -0.1, np.cos(-1.0), np.sin(-1.0)], atol=1e-6)  # the smaller y
    assert np.allclose(row["white_box_b"], [0.5, 0.2, np.cos(0.3), np.sin(0.3)], atol=1e-6)
    assert np.allclose(row["black_box"], [0.6, 0.0, np.cos(2.0), np.sin(2.0)], atol=1e-6)
    swapped = {**poses, "white_box_a": poses["white_box_b"], "white_box_b": poses["white_box_a"]}
    assert np.array_equal(object_state(task, swapped), object_state(task, poses))  # an image cannot tell them apart
    with pytest.raises(ValueError, match="no pose for black_box"):
        object_state(task, {k: v for k, v in poses.items() if k != "black_box"})


def test_each_episode_gets_its_own_start(two_demos):
    states = episode_object_states(two_demos)
    task = make_task("build_bridge")
    assert states.task == "build_bridge" and states.names == tuple(o.name for o in task.objects)
    expected = np.stack([object_state(task, p) for p in dataset_placements(two_demos)])
    assert np.allclose(states.values, expected, atol=1e-6)
    assert not np.allclose(states.values[0], states.values[1])  # the two demos start apart
    stats = states.stats()
    assert np.allclose(stats["min"], states.values.min(0)) and np.allclose(stats["max"], states.values.max(0))


def test_a_dataset_without_simulator_provenance_is_refused(written):
    with pytest.raises(InputError, match="object_state needs every episode's initial object poses"):
        episode_object_states(written["lerobot"])


@pytest.mark.parametrize("settings, message", [
    ({"images": False}, "images: false needs object_state: true"),
    ({"images": False, "object_state": True, "image_resize": (32, 32)}, "image_resize set for a policy without images"),
    ({"images": False, "object_state": True, "object_loss": 1.0}, "object_loss set for a policy without images"),
    ({"object_state": "yes"}, "object_state must be true or false"),
    ({"object_state": True, "preset": "pi0"}, "object_state is a Diffusion Policy setting"),
])
def test_bad_settings_are_refused(settings, message):
    with pytest.raises(ValueError, match=message):
        PolicyTrainConfig(**settings)


def test_the_command_line_refuses_them_with_one_line_and_writes_nothing(written, tmp_path, capfd):
    bad = tmp_path / "bad.yaml"
    bad.write_text("images: false\n")
    refused(capfd, "images: false needs object_state: true", "policy", "train", written["lerobot"], "--out",
            tmp_path / "a", "--config", bad)
    good = tmp_path / "good.yaml"
    good.write_text("object_state: true\nsteps: 2\n")
    line = refused(capfd, "no simulator provenance", "policy", "train", written["lerobot"], "--out", tmp_path / "b",
                   "--config", good)
    assert str(written["lerobot"]) in line
    assert not (tmp_path / "b").exists() and not (tmp_path / ".b.partial").exists()


@pytest.fixture(scope="module")
def state_run(two_demos, tmp_path_factory):
    """A 3-step Diffusion Policy on the state and the object state, without images."""
    config = PolicyTrainConfig(steps=3, batch=8, seed=1, overrides=SMALL, images=False, object_state=True)
    return train_policy(two_demos, tmp_path_factory.mktemp("state") / "run", config, log=lambda line: None)


def test_a_policy_without_images_reads_the_state_and_the_objects(state_run):
    from r2rdreamer.policy.rollout import load_run

    meta = json.loads((state_run / "run.json").read_text())
    assert meta["images"] is False and meta["image_encoder"] is None
    assert meta["object_state"] == {"key": OBJECT_STATE_KEY, "task": "build_bridge",
                                    "objects": ["white_box_a", "white_box_b", "black_box"],
                                    "per_object": ["x", "y", "cos_yaw", "sin_yaw"]}
    policy, pre, post, _ = load_run(state_run)
    assert not policy.config.image_features and policy.config.env_state_feature.shape == (12,)
    assert policy.config.normalization_mapping["ENV"].value == "MIN_MAX"  # scaled like the state, not left raw
    assert not any("rgb_encoder" in name for name, _ in policy.named_parameters())


def test_its_actions_depend_on_where_the_objects_are(state_run, two_demos):
    from r2rdreamer.policy.closed_loop import policy_actions
    from r2rdreamer.policy.rollout import load_run
    from r2rdreamer.policy.sampler import per_trial_noise

    policy, pre, post, meta = load_run(state_run)
    from r2rdreamer.core.actions import ActionSpec

    spec = ActionSpec.from_dict(meta["policy_action_spec"])
    values = episode_object_states(two_demos).values
    state = np.zeros(8, np.float32)

    def first_action(objects: np.ndarray) -> np.ndarray:
        policy.reset()
        with per_trial_noise(policy, [torch.Generator().manual_seed(0)]):
            T, _ = policy_actions(policy, pre, post, spec, meta, [(None, state)], [objects])
        return T[0]

    assert np.allclose(first_action(values[0]), first_action(values[0]))  # the same noise: the same action
    assert not np.allclose(first_action(values[0]), first_action(values[1]))


class PlayBack:
    """Plays its demo's actions back; checks that the rollout feeds no image and the demo's object state."""

    def __init__(self, actions: np.ndarray, objects: np.ndarray) -> None:
        self.actions, self.objects, self.t = torch.from_numpy(actions), torch.from_numpy(objects), 0
        self.config = type("Config", (), {"device": "cpu"})()

    def reset(self) -> None:
        self.t = 0

    def select_action(self, obs):
        assert not any(k.startswith("observation.images.") for k in obs)
        assert torch.equal(obs[OBJECT_STATE_KEY], self.objects.expand(len(obs["task"]), -1))
        a = self.actions[min(self.t, len(self.actions) - 1)]
        self.t += 1
        return a.expand(len(obs["task"]), -1)


def test_the_closed_loop_without_images_renders_nothing_and_solves_the_demo(dataset, monkeypatch):
    import r2rdreamer.sim  # noqa: F401
    from r2rdreamer.policy.closed_loop import run_block
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.provenance import start_state
    from r2rdreamer.sim.world import DEFAULT_CAMERAS

    ep = open_dataset(dataset).episode(0)
    actions = PolicyActions.make(ep.action_spec, "rot6d")
    start = start_state(ep)
    task = make_task(start.task)
    meta = {"camera_key": "observation.images.front", "instruction": ep.task, "images": False,
            "object_state": {"key": OBJECT_STATE_KEY}}

    def no_render(self, *args, **kwargs):
        raise AssertionError("a policy without images made the simulator render")

    monkeypatch.setattr(TabletopEnv, "observe", no_render)
    env = TabletopEnv(task, DEFAULT_CAMERAS[:1], (64, 64))
    try:
        played = PlayBack(actions.to_policy(ep.actions), object_state(task, start.poses))
        trial, = run_block([env], played, lambda o: o, lambda a: a, actions.policy, meta, "front",
                           [(0, start.poses)], int(1.5 * ep.num_frames), 0)
    finally:
        env.close()
    assert trial.success, trial.reason


def test_episodes_of_several_tasks_are_refused_naming_the_dataset(tmp_path):
    from r2rdreamer.policy.objects import one_task
    from r2rdreamer.sim.provenance import StartState

    starts = [StartState("pot_food", {}, np.zeros(7)), StartState("build_bridge", {}, np.zeros(7))]
    with pytest.raises(InputError, match=r"several tasks \(build_bridge, pot_food\): object_state") as err:
        one_task(starts, tmp_path / "mixed", "object_state")
    assert str(tmp_path / "mixed") in str(err.value)
    assert one_task(starts[:1], tmp_path, "object_state") == starts[:1]

"""The recording conditions of a real rig: depth noise strength, a focal error, human-like demos
and an arm that looks unlike its model, each seeded and recorded in the provenance."""

import numpy as np
import pytest

from r2rdreamer.cli import main
from r2rdreamer.core.errors import InputError
from r2rdreamer.io import open_dataset
from r2rdreamer.sim.appearance import Appearance, Lighting, repaint_arm
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.expert import Waypoint, top_down
from r2rdreamer.sim.human import HumanLike
from r2rdreamer.sim.noise import CalibrationError, DepthNoise
from r2rdreamer.sim.tasks import make_task


def _script() -> list[Waypoint]:
    a, b = top_down(np.array([0.4, 0.0, 0.1]), 0.0), top_down(np.array([0.5, 0.1, 0.1]), 0.0)
    return [Waypoint(a, 0.0, 1.0), Waypoint(a, 1.0, 0.5), Waypoint(b, 1.0, 2.0), Waypoint(b, 0.0, 0.5)]


def _same(a: list[Waypoint], b: list[Waypoint]) -> bool:
    return len(a) == len(b) and all(np.array_equal(x.T_world_ee, y.T_world_ee) and (x.gripper, x.duration) ==
                                    (y.gripper, y.duration) for x, y in zip(a, b))


def _closes(wps: list[Waypoint]) -> int:
    g = [0.0] + [w.gripper for w in wps]
    return sum(x > 0.5 >= y for x, y in zip(g[1:], g[:-1]))


def test_a_human_demo_changes_pace_pauses_regrasps_and_trembles_seeded():
    script = _script()
    assert _same(HumanLike(strength=0).waypoints(script, np.random.default_rng(0)), script)
    human = HumanLike(regrasp_prob=1.0, pause_prob=0.0)
    out = human.waypoints(script, np.random.default_rng(0))
    assert _closes(script) == 1 and _closes(out) == 2  # closed, reopened, closed again
    assert [w.gripper for w in out][:6] == [0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    moves = [w for w in out if any(w.T_world_ee is s.T_world_ee and w.gripper == s.gripper for s in script)]
    assert all(1 / 1.5 - 1e-9 <= m.duration / s.duration <= 1.5 + 1e-9 for m, s in zip(moves[-3:], script[-3:]))
    paused = HumanLike(pause_prob=1.0, regrasp_prob=0.0).waypoints(script, np.random.default_rng(1))
    assert len(paused) == 2 * len(script) and all(0.3 <= w.duration <= 1.0 for w in paused[1::2])
    assert _same(out, human.waypoints(script, np.random.default_rng(0)))
    commands = np.tile(np.eye(4), (400, 1, 1))
    shaken = human.tremor(commands, np.random.default_rng(2))
    assert 0.001 < shaken[:, :3, 3].std() < 0.002 and np.array_equal(shaken[:, :3, :3], commands[:, :3, :3])
    assert np.abs(np.diff(shaken[:, 0, 3])).mean() < np.abs(shaken[:, 0, 3]).mean()  # smooth, not white
    with pytest.raises(ValueError):
        HumanLike(speed=0.5)


def test_noise_strength_and_focal_error():
    assert DepthNoise.of_strength(1.0) == DepthNoise()
    strong = DepthNoise.of_strength(2.0)
    assert strong.sigma_at_1m == 2 * DepthNoise().sigma_at_1m and strong.edge_dropout == 1.0
    depth, rgb = np.full((50, 50), 1.0, np.float32), np.full((50, 50, 3), 200, np.uint8)
    assert np.array_equal(DepthNoise.of_strength(0.0).apply(depth, rgb, np.random.default_rng(0)), depth)
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    stated = CalibrationError(focal_pct=1.0).stated_K(K, np.random.default_rng(0))
    assert abs(abs(stated[0, 0] / 600.0 - 1) - 0.01) < 1e-12 and stated[0, 0] == stated[1, 1]
    assert np.array_equal(stated[:, 2], K[:, 2])
    rng = np.random.default_rng(0)
    assert np.array_equal(CalibrationError().stated_K(K, rng), K) and rng.random() == np.random.default_rng(0).random()


def test_a_repainted_arm_and_drifting_light_render_differently_and_are_restored():
    env = TabletopEnv(make_task("build_bridge"), size=(64, 48))
    task = env.task
    env.reset(task.sample_poses(np.random.default_rng(0)))
    before = env.observe()["front"]
    scene = (before[2] == 0) & (before[1] > 0)  # table, rack and arm: no task object, in range
    lighting = Lighting(env.world.model)
    lighting.scale(1.3)
    brighter = env.observe()["front"][0]
    lighting.scale(1.0)
    assert brighter.astype(float).mean() > before[0].astype(float).mean() + 5
    assert np.array_equal(env.observe()["front"][0], before[0])
    assert repaint_arm(env.world, (0.1, 0.1, 0.1, 1.0)) > 5
    after = env.observe()["front"][0]
    changed = np.abs(after.astype(int) - before[0].astype(int)).sum(-1) > 30
    # the arm's share of those pixels changes colour; no task object does
    assert changed.any() and not changed[before[2] > 0].any() and changed[scene].mean() > 0.05
    look = Appearance(light_drift=0.3)
    scales = [look.light_scale(t, 100, 0.0) for t in range(100)]
    assert 0.69 < min(scales) and max(scales) < 1.31 and max(scales) - min(scales) > 0.5
    env.close()


def test_sim_record_realistic_states_its_conditions_and_refuses_bad_strengths(tmp_path, capsys):
    out = tmp_path / "real"
    assert main(["sim", "record", "--task", "build_bridge", "--episodes", "1", "--seed", "1", "--out", str(out),
                 "--size", "64x48", "--realistic", "--human", "0.5", "--quiet"]) == 0
    ep = open_dataset(out).episode(0)
    sim = ep.provenance.extra["sim"]
    assert sim["conditions"]["human"]["strength"] == 0.5 and sim["conditions"]["appearance"] is not None
    assert sim["conditions"]["noise"] == DepthNoise().to_dict()
    assert sim["conditions"]["calibration"] == {"translation_m": 0.02, "rotation_deg": 2.0, "focal_pct": 1.0}
    K = np.asarray(ep.cameras["front"].K)
    true_f = 0.5 * 48 / np.tan(np.deg2rad(sim["true_fovy_deg"]["front"]) / 2)
    assert abs(abs(K[0, 0] / true_f - 1) - 0.01) < 1e-6 and 0 <= sim["light_phase"] < 2 * np.pi
    assert (np.asarray(ep.cameras["front"].depth[5]) == 0).mean() > 0.01  # drop-out
    # the judge films the replay with the true camera, arm colour and light: the source comes back
    assert main(["sim", "replay", str(out), "--render", str(tmp_path / "truth"), "--out", str(tmp_path / "r.json"),
                 "--quiet"]) == 0
    truth = open_dataset(tmp_path / "truth").episode(0).cameras["front"].rgb
    src = ep.cameras["front"].rgb
    err = [np.abs(np.asarray(truth[t], float) - np.asarray(src[t], float)).mean() for t in (0, 20, 40)]
    assert max(err) < 4.0, err
    clean = tmp_path / "clean"
    assert main(["sim", "record", "--task", "build_bridge", "--episodes", "1", "--seed", "1", "--out", str(clean),
                 "--size", "64x48", "--quiet"]) == 0
    assert "conditions" not in open_dataset(clean).episode(0).provenance.extra["sim"]
    capsys.readouterr()
    for bad, field in ((["--noise", "-1"], "--noise"), (["--human", "-0.5"], "--human"),
                       (["--calibration-error", "0.02,2,1,4"], "--calibration-error")):
        code = main(["sim", "record", "--task", "build_bridge", "--out", str(tmp_path / "bad"), "--size", "64x48",
                     "--quiet", *bad])
        err = capsys.readouterr().err.strip()
        assert code == 2 and field in err and len(err.splitlines()) == 1 and not (tmp_path / "bad").exists()


def test_a_recorded_appearance_round_trips_and_a_damaged_one_names_its_field():
    look = Appearance(arm_rgba=(0.5, 0.4, 0.3, 1.0), light_drift=0.2, light_periods=2.0)
    assert Appearance.from_dict(look.to_dict()) == look
    for bad, field in (({"arm_rgba": [0.5, 0.4]}, "look.arm_rgba"), ({"light_drift": "x"}, "look.light_drift"),
                       ({"arm_rgba": [2.0, 0.0, 0.0, 1.0]}, "look"), ({"colour": 1}, "look")):
        with pytest.raises(InputError) as err:
            Appearance.from_dict(bad, "look")
        assert err.value.where == field

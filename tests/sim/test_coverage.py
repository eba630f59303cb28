"""Workspace demos (disjoint from the evaluation set) and the coverage of the evaluation set."""

import numpy as np
import pytest

from r2rdreamer.sim.coverage import coverage, covered_ranges
from r2rdreamer.sim.record import demo_seed
from r2rdreamer.sim.tasks import TASKS, make_task
from r2rdreamer.sim.tasks.base import EVALUATION_SEED, NUM_EVALUATION, pose


def test_workspace_demos_spread_over_the_workspace_and_never_repeat_an_evaluation_configuration():
    for name in TASKS:
        task = make_task(name)
        evaluation = task.evaluation_set()
        # the seeds a careless protocol would use: the evaluation's own, with attempt 0
        demos = [task.sample_poses(np.random.default_rng(demo_seed(EVALUATION_SEED + i, 0, "workspace")), "workspace")
                 for i in range(NUM_EVALUATION)]
        for d, e in zip(demos, evaluation):
            assert any(not np.allclose(d[k], e[k]) for k in e), name
        # a source-placement demo seeded [s, 0] would repeat evaluation configuration s's draw
        assert np.random.default_rng(demo_seed(EVALUATION_SEED, 0)).random() == \
            np.random.default_rng(EVALUATION_SEED).random()
        # spread over the workspace, inside it
        for obj in task.objects:
            xy = np.array([d[obj.name][:2, 3] for d in demos])
            assert (np.ptp(xy, axis=0) > 0.4 * np.array([np.ptp(obj.workspace.x), np.ptp(obj.workspace.y)])).all()
            for p in xy:
                assert obj.workspace.contains(p), (name, obj.name, p)


def test_coverage_counts_configurations_inside_every_objects_box():
    placements = [{"a": pose(x, y, 0.0, yaw), "b": pose(0.5, 0.0, 0.0, 0.0)}
                  for x, y, yaw in [(0.3, -0.2, -0.5), (0.6, 0.2, 0.5), (0.45, 0.0, 0.0)]]
    lo, hi, centre = covered_ranges(placements)["a"]
    np.testing.assert_allclose(lo, [0.3, -0.2, -0.5])
    np.testing.assert_allclose(hi, [0.6, 0.2, 0.5])
    assert abs(centre) < 1e-12
    inside = {"a": pose(0.4, 0.1, 0.0, 0.2), "b": pose(0.5, 0.0, 0.0, 0.0)}
    outside_x = {"a": pose(0.7, 0.1, 0.0, 0.2), "b": pose(0.5, 0.0, 0.0, 0.0)}
    outside_yaw = {"a": pose(0.4, 0.1, 0.0, 0.8), "b": pose(0.5, 0.0, 0.0, 0.0)}
    outside_b = {"a": pose(0.4, 0.1, 0.0, 0.2), "b": pose(0.51, 0.0, 0.0, 0.0)}
    assert coverage([inside, outside_x, outside_yaw, outside_b], placements) == 0.25
    assert coverage([{"c": pose(0, 0, 0, 0)}], placements) == 0.0  # an object no placement has
    # yaw on the circle: placements around +-pi cover pi - 0.1 and -pi + 0.1, not 0
    wrap = [{"a": pose(0.4, 0.0, 0.0, yaw)} for yaw in (np.pi - 0.2, -np.pi + 0.2)]
    near_pi = [{"a": pose(0.4, 0.0, 0.0, y)} for y in (np.pi - 0.1, -np.pi + 0.1, 0.0)]
    assert coverage(near_pi, wrap) == 2 / 3


def test_nearest_demo_distance_is_the_worst_object_of_the_nearest_demo():
    from r2rdreamer.sim.coverage import nearest_demo_distance

    def config(a, b):
        return {"a": pose(*a, 0.0, 0.0), "b": pose(*b, 0.0, 0.0)}

    demos = [config((0.4, 0.0), (0.5, 0.2)), config((0.6, -0.2), (0.4, 0.1))]
    evaluation = [config((0.4, 0.03), (0.5, 0.24)),   # demo 0: a 3 cm off, b 4 cm off -> 4 cm
                  config((0.6, -0.2), (0.4, 0.1)),    # demo 1 itself -> 0
                  config((0.4, 0.0), (0.4, 0.1))]     # a matches demo 0, b demo 1: no demo is near both
    d = nearest_demo_distance(evaluation, demos)
    np.testing.assert_allclose(d[:2], [0.04, 0.0], atol=1e-12)
    assert abs(d[2] - min(0.1 * np.sqrt(2), np.hypot(0.2, 0.2))) < 1e-12
    # look-alikes: swapping them changes nothing
    swapped = [{"a": c["b"], "b": c["a"]} for c in evaluation]
    np.testing.assert_allclose(nearest_demo_distance(swapped, demos, [("a", "b")]),
                               nearest_demo_distance(evaluation, demos, [("a", "b")]))
    with pytest.raises(ValueError, match="different objects"):
        nearest_demo_distance(evaluation, [{"a": pose(0, 0, 0, 0)}])


def test_demo_density_refuses_a_cell_of_an_earlier_task_revision(tmp_path):
    """Its distances are to the current held-out set: a summary judged on another is refused."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from r2rdreamer.cli import main

    data = tmp_path / "pot_food.hdf5"
    assert main(["sim", "record", "--task", "pot_food", "--episodes", "1", "--seed", "0", "--out", str(data),
                 "--size", "32x24", "--quiet"]) == 0
    now = make_task("pot_food").revision
    root = Path(__file__).resolve().parents[2]
    for have in (now - 1, now):
        cell = tmp_path / f"rev{have}.json"
        cell.write_text(json.dumps({"task": "pot_food", "cell": "30", "extra": {"task_revision": have},
                                    "outcomes": [{"index": i, "success": i < 3} for i in range(NUM_EVALUATION)]}))
        done = subprocess.run([sys.executable, str(root / "benchmarks" / "demo_density.py"), "--cell", str(cell),
                               "--data", str(data)], capture_output=True, text=True, cwd=root, timeout=120)
        refused = f"(task revision {have}) and {data} (revision {now}): pot_food is at revision {now}"
        assert (refused in done.stderr) == (have != now), done.stderr
        assert (done.returncode != 0) == (have != now), done.stderr

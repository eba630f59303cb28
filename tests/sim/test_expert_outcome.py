"""``expert_outcome``: the scripted expert's verdict without frames, the same as recording it."""

import numpy as np

from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.record import expert_outcome, record_demo
from r2rdreamer.sim.tasks import make_task
from r2rdreamer.sim.world import DEFAULT_CAMERAS


def test_the_unrendered_expert_ends_where_the_recorded_one_does():
    task = make_task("pot_food")
    solvable = task.evaluation_set()[0]
    unreachable = {**solvable, "onion": solvable["onion"].copy()}
    unreachable["onion"][:2, 3] = (1.3, 0.0)  # beyond the arm's reach: the expert cannot pick it
    seen, blind = TabletopEnv(task, DEFAULT_CAMERAS[:1], (64, 48)), TabletopEnv(task, size=None)
    try:
        assert blind.renderers == {}
        for poses, solved in [(solvable, True), (unreachable, False)]:
            rec = record_demo(seen, poses, "e", seed=0)
            rec.store.close()
            ok, reason = expert_outcome(blind, poses)
            assert (ok, reason) == (rec.success, rec.reason) and ok is solved, (ok, reason, rec.reason)
            for name, T in seen.object_poses().items():
                np.testing.assert_allclose(blind.object_poses()[name], T, atol=1e-9, err_msg=name)
    finally:
        seen.close()
        blind.close()

"""IK on random reachable Panda poses (FK of uniformly random joint configurations).

    .venv/bin/python benchmarks/ik.py [--poses 1000]

Prints the success rate within 1 mm / 0.01 rad (up to 20 random restarts) and the time per
target. Target: >= 99%.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from r2rdreamer.robot.descriptions import PANDA_ARM_JOINTS, PANDA_BASE_LINK, PANDA_EE_LINK, panda_urdf
from r2rdreamer.robot.model import RobotModel

HOME = np.array([0.0, -0.6, 0.0, -2.4, 0.0, 1.8, 0.785])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=1000)
    args = ap.parse_args()
    panda = RobotModel(panda_urdf(), PANDA_BASE_LINK, PANDA_EE_LINK, PANDA_ARM_JOINTS, num_samples=10)
    rng = np.random.default_rng(0)
    times, ok, restarts = [], 0, []
    for _ in range(args.poses):
        target = panda.T_base_ee(rng.uniform(panda.q_low, panda.q_high))
        t0 = time.perf_counter()
        result = panda.ik(target, HOME, rng)
        times.append(time.perf_counter() - t0)
        ok += result.success
        restarts.append(result.restarts)
    t = np.array(times) * 1000
    print(f"IK success {ok}/{args.poses} = {ok / args.poses:.3f} within 1 mm / 0.01 rad (target >= 0.99); "
          f"median {np.median(t):.2f} ms, p90 {np.percentile(t, 90):.2f} ms, p99 {np.percentile(t, 99):.1f} ms per target; "
          f"solved without a restart {np.mean(np.array(restarts) == 0):.2f}")


if __name__ == "__main__":
    main()

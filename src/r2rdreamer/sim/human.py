"""Human-like demonstrations: the scripted expert's waypoints performed the way a teleoperator
performs them (``sim record --human``).

A person's demo is not a min-jerk script: the pace changes from one motion to the next, the
hand stops to look, it trembles, and now and then a grasp is closed, reopened and closed again
after a small correction. ``HumanLike`` turns the expert's waypoint list into such a demo
(seeded), and adds tremor to the dense command stream; the recorder keeps only the runs that
still succeed, as a person keeps only the demos that worked.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from r2rdreamer.core.actions import gripper_closed
from r2rdreamer.sim.expert import Waypoint, above


@dataclass(frozen=True)
class HumanLike:
    """Attributes (``strength`` scales every effect; 0 gives the script back):
        speed: each motion takes its scripted duration times ``exp(u)``, ``u`` uniform in
            ``[-log(speed), log(speed)]`` (a pace factor between 1/speed and speed).
        pause_prob, pause_s: after each motion, a pause of ``pause_s`` seconds (uniform in the
            range) with this probability.
        tremor_m: the standard deviation of a smooth (``tremor_frames``-frame) positional
            tremor added to every command, metres.
        regrasp_prob: per grasp, the probability of a corrective re-grasp: close, reopen, lift
            ``regrasp_lift_m``, come back down and close again.
    """

    strength: float = 1.0
    speed: float = 1.5
    pause_prob: float = 0.2
    pause_s: tuple[float, float] = (0.3, 1.0)
    tremor_m: float = 0.0015
    tremor_frames: int = 4
    regrasp_prob: float = 0.3
    regrasp_lift_m: float = 0.01

    def __post_init__(self) -> None:
        if self.strength < 0 or self.speed < 1 or not 0 <= self.pause_prob <= 1 or not 0 <= self.regrasp_prob <= 1:
            raise ValueError("strength >= 0, speed >= 1 and probabilities in [0, 1] are required")

    def to_dict(self) -> dict:
        return asdict(self)

    def waypoints(self, waypoints: list[Waypoint], rng: np.random.Generator) -> list[Waypoint]:
        """The expert's ``waypoints`` with the pace, pauses and re-grasps of a person."""
        s = self.strength
        out: list[Waypoint] = []
        gripper = 0.0
        for wp in waypoints:
            pace = float(np.exp(rng.uniform(-1, 1) * s * np.log(self.speed)))
            closes = bool(gripper_closed(wp.gripper)) and not gripper_closed(gripper)
            if closes and rng.random() < s * self.regrasp_prob and out:
                T = out[-1].T_world_ee
                out += [Waypoint(T, 1.0, wp.duration * pace), Waypoint(T, 0.0, 0.4),
                        Waypoint(above(T, self.regrasp_lift_m), 0.0, 0.5), Waypoint(T, 0.0, 0.5)]
            out.append(Waypoint(wp.T_world_ee, wp.gripper, wp.duration * pace))
            if rng.random() < s * self.pause_prob:
                out.append(Waypoint(wp.T_world_ee, wp.gripper, float(rng.uniform(*self.pause_s))))
            gripper = wp.gripper
        return out

    def tremor(self, commands: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``commands (T, 4, 4)`` with a smooth positional tremor (metres, world frame) added."""
        out = np.array(commands, dtype=np.float64)
        if self.strength == 0 or self.tremor_m == 0:
            return out
        k = max(1, self.tremor_frames)
        white = rng.standard_normal((len(out) + k - 1, 3))
        smooth = np.stack([np.convolve(white[:, i], np.ones(k) / np.sqrt(k), mode="valid") for i in range(3)], 1)
        out[:, :3, 3] += self.strength * self.tremor_m * smooth
        return out

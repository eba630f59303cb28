"""The recording conditions of a real rig, for ``sim record`` (each off by default).

- ``noise``: RealSense-like depth noise and drop-out (``DepthNoise``).
- ``calibration``: a stated camera pose and focal length that are off (``CalibrationError``).
- ``human``: a teleoperator's pace, pauses, tremor and re-grasps (``HumanLike``).
- ``appearance``: an arm painted unlike its URDF and light that changes (``Appearance``).

``Conditions.to_dict`` goes to the recorded episodes' provenance (``sim.conditions``), so a
dataset says how it was degraded.
"""

from __future__ import annotations

from dataclasses import dataclass

from r2rdreamer.sim.appearance import Appearance
from r2rdreamer.sim.human import HumanLike
from r2rdreamer.sim.noise import CalibrationError, DepthNoise


@dataclass(frozen=True)
class Conditions:
    noise: DepthNoise | None = None
    calibration: CalibrationError | None = None
    human: HumanLike | None = None
    appearance: Appearance | None = None

    @classmethod
    def realistic(cls) -> "Conditions":
        """Every condition at its default strength, with a 1% focal error."""
        return cls(DepthNoise(), CalibrationError(focal_pct=1.0), HumanLike(), Appearance())

    @property
    def clean(self) -> bool:
        return all(v is None for v in (self.noise, self.calibration, self.human, self.appearance))

    def to_dict(self) -> dict:
        return {k: (None if v is None else v.to_dict()) for k, v in
                (("noise", self.noise), ("calibration", self.calibration), ("human", self.human),
                 ("appearance", self.appearance))}

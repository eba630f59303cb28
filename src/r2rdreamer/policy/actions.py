"""The policy's action target: the dataset's actions re-encoded with a continuous rotation.

Our datasets store end-effector poses with an axis-angle rotation (``ActionSpec``). Axis-angle
is discontinuous at a rotation of pi, which is where a top-down gripper lives: the same
orientation is written ``+r`` in one demo and ``-r`` in another, and a regression target that
averages the two points nowhere. The policy therefore learns (by default) the 6D rotation of
Zhou et al. (``rot6d``: the first two columns of the rotation matrix, continuous everywhere),
and its predictions are decoded with Gram-Schmidt at rollout time. Joint-space and unspecified
actions pass through unchanged.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from r2rdreamer.core.actions import ActionSpec, RotationFormat
from r2rdreamer.core.errors import InputError

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)  # the q01..q99 stats lerobot's quantile normalisers read


@dataclasses.dataclass(frozen=True)
class PolicyActions:
    """Converts between a dataset's action layout and the policy's.

    Attributes:
        dataset: the layout the dataset's ``action`` column is written in.
        policy: the layout the policy learns and predicts (``dataset`` with ``rotation``).
    """

    dataset: ActionSpec
    policy: ActionSpec

    @classmethod
    def make(cls, dataset: ActionSpec, rotation: RotationFormat | None) -> "PolicyActions":
        """``rotation=None`` keeps the dataset's encoding."""
        if rotation is None or dataset.kind != "ee_pose_absolute":
            return cls(dataset, dataset)
        return cls(dataset, dataclasses.replace(dataset, rotation=rotation))

    @property
    def identity(self) -> bool:
        return self.dataset == self.policy

    def to_policy(self, actions: np.ndarray) -> np.ndarray:
        """Dataset actions ``(*, D)`` -> policy actions ``(*, D')``, float32."""
        a = np.asarray(actions)
        if a.shape[-1] != self.dataset.size:
            raise InputError(f"actions have {a.shape[-1]} columns, the action layout {self.dataset.size}", "action")
        if self.identity:
            return a.astype(np.float32)
        flat = a.reshape(-1, a.shape[-1])
        T, g = self.dataset.decode(flat)
        return self.policy.encode(T, g).astype(np.float32).reshape(*a.shape[:-1], self.policy.size)

    def stats(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        """Normalisation statistics of the policy's actions over every frame ``actions (N, D)``."""
        p = self.to_policy(actions).astype(np.float64)
        out = {"mean": p.mean(0), "std": p.std(0), "min": p.min(0), "max": p.max(0), "count": np.array([len(p)])}
        for q in QUANTILES:
            out[f"q{round(100 * q):02d}"] = np.quantile(p, q, axis=0)
        return out


def read_actions(root: Path) -> np.ndarray:
    """Every frame's ``action`` of a LeRobot dataset ``(N, D)``, read from its parquet files."""
    import pyarrow.parquet as pq

    files = sorted((Path(root) / "data").rglob("*.parquet"))
    if not files:
        raise InputError("has no data/*.parquet files", str(root))
    cols = [pq.read_table(f, columns=["action"]).column("action").to_pylist() for f in files]
    return np.asarray([row for col in cols for row in col], dtype=np.float64)


class ReencodedDataset:
    """A ``LeRobotDataset`` whose items' ``action (H, D)`` are in the policy's layout."""

    def __init__(self, base, actions: PolicyActions):
        self.base, self.actions = base, actions
        # features of shape (1,) read as windows of several frames: key -> (frames, 1); lerobot
        # drops their last axis, the policy needs it
        deltas = getattr(base, "delta_timestamps", None) or {}
        self.scalar_windows = {k: (len(d), 1) for k, d in deltas.items()
                               if k != "action" and list(base.meta.features.get(k, {}).get("shape", [])) == [1]}

    def __len__(self) -> int:
        return len(self.base)

    def __getitem__(self, i: int) -> dict:
        import torch

        item = self.base[i]
        item["action"] = torch.from_numpy(self.actions.to_policy(item["action"].numpy()))
        for key, shape in self.scalar_windows.items():
            if item[key].ndim == 1:
                item[key] = item[key].reshape(*shape)
        return item


def floor_spread(stats: dict[str, np.ndarray], min_range: float) -> dict[str, np.ndarray]:
    """Normalisation statistics with every dimension's spread raised to at least ``min_range``.

    lerobot's min-max normaliser maps each dimension's [min, max] to [-1, 1] however narrow it
    is. A dimension that barely moves in the data (a top-down gripper's tilt in rot6d: a range of
    1e-4) then becomes numerical noise stretched to [-1, 1]: the diffusion loss is dominated by
    targets nothing can predict, and for the state a rollout's tiny deviation becomes an input
    far outside the training range. As Diffusion Policy's own normaliser does for such
    dimensions, they are not stretched: [min, max] is widened about its centre to ``min_range``
    (in the dimension's units: m, rad, unitless rot6d, gripper 0..1), the std raised to
    ``min_range / 2`` and the quantiles kept inside the widened range. Wider dimensions are
    unchanged. ``stats``: lerobot's per-feature stats (``min``, ``max``, ``mean``, ``std``,
    optional ``q01``..``q99``), each ``(D,)``."""
    if min_range <= 0:
        return dict(stats)
    out = {k: np.asarray(v, dtype=np.float64).copy() for k, v in stats.items()}
    lo, hi = out["min"], out["max"]
    narrow = (hi - lo) < min_range
    centre = (lo + hi) / 2
    lo[narrow], hi[narrow] = centre[narrow] - min_range / 2, centre[narrow] + min_range / 2
    if "std" in out:
        out["std"] = np.maximum(out["std"], min_range / 2)
    qs = sorted(k for k in out if k.startswith("q") and k[1:].isdigit())
    if len(qs) >= 2:  # the outer quantiles span the floor too (lerobot's quantile normalisers)
        a, b = out[qs[0]], out[qs[-1]]
        thin = (b - a) < min_range
        mid = (a + b) / 2
        a[thin], b[thin] = mid[thin] - min_range / 2, mid[thin] + min_range / 2
    return out

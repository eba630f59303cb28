"""Source episodes in, augmented episodes out: lift -> parse -> sample + co-edit -> project ->
complete, one augmented episode at a time.

``render_plan`` renders one co-edit plan of a source episode into an ``Episode`` (``jobs.py``
plans and renders many, in one process or several): the completed RGB video at the output
resolution, the edited joints, EE poses and gripper, actions in the source's layout, and
provenance (the plan, the seed, the config hash, the edited start; the source's own
provenance blocks travel unchanged). On request also a control episode: the same demo showing
the control video, with the unknown pixels as its mask. Frames go to a disk-backed store, so
memory does not grow with episode length or with ``num``.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from r2rdreamer import __version__
from r2rdreamer.completion.base import Completion, CompletionContext
from r2rdreamer.augment.config import RunConfig
from r2rdreamer.editing.plan import EditPlan
from r2rdreamer.core.episode import CameraStream, Episode, Provenance, RobotStream
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.framestore import FrameStore
from r2rdreamer.projection.video import ControlVideo, FrameEdit
from r2rdreamer.scene.source import SourceScene


@dataclass
class StageTimes:
    """Seconds spent per stage, summed over a run."""

    seconds: Counter = field(default_factory=Counter)

    def add(self, stage: str, t0: float) -> float:
        now = time.perf_counter()
        self.seconds[stage] += now - t0
        return now


def _resized(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    if (image.shape[1], image.shape[0]) == tuple(size):
        return image
    return cv2.resize(image, tuple(size), interpolation=cv2.INTER_AREA)


def frame_edits(plan: EditPlan) -> Iterator[FrameEdit]:
    """The projection stage's per-frame edits of a co-edit plan, in order: the adapter from
    editing's output to projection's input (neither stage imports the other)."""
    for t, f in enumerate(plan.source_frames):
        yield FrameEdit(int(f), plan.joint_positions[t], float(plan.gripper_state[t]),
                        {k: plan.object_transforms[t, j] for j, k in enumerate(plan.object_ids)})


def start_record(source: Episode, plan: EditPlan) -> dict[str, Any]:
    """The edited start of an augmented episode: per object name, the world-frame transform
    applied on the left to the *originally recorded* initial pose (composed with the source's
    own edit when the source was itself augmented), and the edited start joints. Consumers that
    know the original poses (e.g. a simulator's provenance) rebuild the edited ones from it."""
    prior = ((source.provenance.extra.get("augment") or {}).get("start") or {}).get("object_transforms", {})
    transforms = {}
    for j, k in enumerate(plan.object_ids):
        name = plan.object_names[j]
        T = plan.initial_transforms[k]
        if name in prior:
            T = T @ np.asarray(prior[name], dtype=np.float64)
        transforms[name] = T.tolist()
    return {"object_transforms": transforms, "q_start": plan.q_start.tolist()}


@dataclass
class Rendered:
    """One rendered plan. ``episode``: the augmented demo; ``control``: with
    ``output.save_control``, the same demo whose camera shows the control video and whose mask
    marks the unknown pixels (label ``HOLE``), for ``score`` (None otherwise). Their frames live
    in ``store``: close it once both are written."""

    episode: Episode
    control: Episode | None
    store: FrameStore


HOLE = 1  # the control episode's mask label of an unknown pixel (Q plus pixels nothing hit)


def control_stream(camera: str) -> str:
    """The frame-store stream of ``camera``'s control video and hole mask."""
    return f"{camera}_control"


def render_plan(scene: SourceScene, plan: EditPlan, completion: Completion, config: RunConfig,
                times: StageTimes, episode_id: str, keep_control: bool = False,
                store_root: Path | None = None) -> Rendered:
    """The augmented episode of one plan, rendered in the plan's camera at the output size
    (frames in a store under ``store_root``, default the system's temporary folder).
    ``keep_control`` keeps the control video and hole mask in the store (for previews) even
    when no control episode is made."""
    ep = scene.episode
    cam_name = scene.camera.name
    camera = plan.camera.resized(config.output.size)  # rendered at the output size directly
    ctl = control_stream(cam_name)
    save = config.output.save_control or keep_control
    store = FrameStore([cam_name] + ([ctl] if save else []), plan.num_frames, camera.size,
                       kinds={cam_name: ("rgb",), ctl: ("rgb", "masks")}, root=store_root)
    try:
        t0 = time.perf_counter()
        video = ControlVideo(scene, camera, config.projection)
        env = video.background_layer
        reference = _resized(np.asarray(scene.camera.rgb[0]), camera.size) if video.is_source_camera else None
        seed = int(np.random.SeedSequence([plan.seed, plan.source_index, plan.augment_index]).generate_state(1)[0])
        context = CompletionContext(ep.task, reference, None if env is None else env.rgb,
                                    None if env is None else env.hit, seed)
        t0 = times.add("project", t0)

        def controls():
            nonlocal t0
            for t, edit in enumerate(frame_edits(plan)):
                frame = video.frame(edit)
                t0 = times.add("project", t0)
                if save:
                    store.put(t, ctl, "rgb", frame.rgb)
                    store.put(t, ctl, "masks", frame.unknown.astype(np.uint16) * HOLE)
                yield frame

        for t, rgb in enumerate(completion.complete(controls(), context)):
            store.put(t, cam_name, "rgb", rgb)
            t0 = times.add("complete", t0)
    except BaseException:
        store.close()
        raise
    # the source's provenance travels unchanged (e.g. a simulator's block); the edit is ours
    extra: dict[str, Any] = {k: v for k, v in ep.provenance.extra.items() if k != "augment"}
    extra["augment"] = {**plan.to_dict(), "start": start_record(ep, plan), "config_hash": config.digest(),
                        "tool_version": __version__, "completion": completion.name}
    episode = Episode(
        episode_id=episode_id, task=ep.task, fps=ep.fps,
        cameras={cam_name: CameraStream(cam_name, store.frames(cam_name, "rgb"), camera.K, camera.T_world_cam)},
        robot=RobotStream(ep.robot.description, plan.joint_positions, plan.states, plan.gripper_state),
        actions=plan.actions(ep.action_spec), action_spec=ep.action_spec, object_names=dict(ep.object_names),
        provenance=Provenance("r2rdreamer.augment", ep.episode_id, plan.seed, __version__, extra))
    control = None
    if config.output.save_control:
        stream = CameraStream(cam_name, store.frames(ctl, "rgb"), camera.K, camera.T_world_cam,
                              masks=store.frames(ctl, "masks"))
        control = dataclasses.replace(episode, cameras={cam_name: stream}, object_names={HOLE: "unknown"})
    return Rendered(episode, control, store)


def check_source(episode: Episode, config: RunConfig, where: str) -> None:
    """Refuse, before anything is written, a source episode augment cannot edit: no calibrated
    camera with depth and object masks, no task objects named, unknown action layout, or a
    gripper that never closes (no skill to edit) while no manual parse is given."""
    name = config.camera or next(iter(episode.cameras))
    if name not in episode.cameras:
        raise InputError(f"no camera {name!r} (have {sorted(episode.cameras)})", f"{where}: camera")
    cam = episode.cameras[name]
    if not cam.has_calibration:
        raise InputError("has no calibration (K and T_world_cam); pass --calibration", f"{where}: cameras.{name}")
    if cam.depth is None:
        raise InputError("has no depth", f"{where}: cameras.{name}.depth")
    if cam.masks is None or not episode.object_names:
        raise InputError("has no object masks (a label feature or mask folder naming the task objects); augment "
                         "edits the masked objects", f"{where}: cameras.{name}.masks")
    if episode.action_spec.kind not in ("ee_pose_absolute", "joint_position"):
        raise InputError("augment needs to know what the actions mean (ee_pose_absolute or joint_position); "
                         "describe them with --calibration", f"{where}: action_spec")
    if config.editing.segments is None:
        grip = episode.robot.gripper
        if episode.action_spec.gripper:
            grip = np.asarray(episode.actions)[:, -1]
        if grip is None or not (np.asarray(grip) >= config.editing.parse.closed_above).any():
            raise InputError("the gripper never closes: there is no grasp to edit (give editing.segments to parse "
                             "it by hand)", f"{where}: gripper")


def augmented_id(source_episode: str, augment_index: int) -> str:
    return f"{source_episode}_aug{augment_index:04d}"

"""``r2rdreamer view RUN --episode K``: a rerun recording (``.rrd``) of one augmented episode, to
see in 3D what the edit did. The episode's plan is drawn again from its seed and indices (a plan
depends on them alone) on the source read as the run read it; on one ``frame`` timeline:

- ``world/source/<object>`` and ``world/edited/<object>``: the object's partial point cloud as
  lifted from the source frame, and moved by the plan (world frame, metres);
- ``world/arm``: the arm's surface samples posed at the edited joints;
- ``world/source_ee_path``, ``world/edited_ee_path`` (static) and ``world/edited_ee``: the
  end-effector paths and the edited end effector now;
- ``world/source_camera``, ``world/target_camera``: the cameras' poses and pinholes (static);
- ``images/control``, ``images/holes``, ``images/completed``: the control video, its unknown
  pixels and the episode's completed frame, at the output size.

The file is written whole (temporary name, then renamed); the viewer is the user's own
(``rerun FILE.rrd``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from r2rdreamer.augment.config import RunConfig
from r2rdreamer.augment.jobs import SourceJobs, SourceSpec
from r2rdreamer.augment.render import frame_edits
from r2rdreamer.augment.report import REPORT_JSON, load_run_report
from r2rdreamer.core.errors import InputError
from r2rdreamer.core.mapping import from_mapping
from r2rdreamer.io import open_dataset
from r2rdreamer.io.base import atomic_output

MAX_POINTS = 4000  # per object and frame in the recording (a uniform subsample)


def _thin(points: np.ndarray, colors: np.ndarray | None = None):
    step = max(1, -(-len(points) // MAX_POINTS))
    return points[::step], None if colors is None else colors[::step]


def _run_inputs(run: Path) -> tuple[dict, RunConfig]:
    path = run / REPORT_JSON
    report = load_run_report(run)
    if "config_mapping" not in report or "inputs" not in report:
        raise InputError("was made by an older version that did not record its config; re-run augment", str(path))
    if report["inputs"].get("prompts"):
        raise InputError("segmented its source from prompts into a folder it removed; segment the source with "
                         "`r2rdreamer segment` and augment that to view it", str(path))
    return report, from_mapping(RunConfig, report["config_mapping"], "config_mapping")


def _episode_index(report: dict, episode: str) -> int:
    ids = report.get("episodes", [])
    if episode.isdigit() and int(episode) < len(ids):
        return int(episode)
    if episode in ids:
        return ids.index(episode)
    raise InputError(f"no episode {episode!r} (the run has {len(ids)}: 0..{len(ids) - 1} or an id such as "
                     f"{ids[0] if ids else 'none'})", "--episode")


def _pose(rr, T: np.ndarray):
    return rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3])


def view_episode(run: Path, episode: str, out: Path | None = None) -> Path:
    """Write the recording of ``run``'s episode ``episode`` (an index or an id) to ``out``
    (default ``RUN/views/<id>.rrd``); returns its path."""
    try:
        import rerun as rr
    except ImportError:
        raise InputError("needs the rerun SDK: pip install -e '.[view]'", "view") from None

    run = Path(run)
    report, config = _run_inputs(run)
    index = _episode_index(report, str(episode))
    episode_id = report["episodes"][index]
    augmented = open_dataset(run / "dataset").episode(index)
    meta = augmented.provenance.extra["augment"]
    inputs = report["inputs"]
    source = open_dataset(Path(inputs["source"]), inputs["from_format"])
    ids = [source.episode(i).episode_id for i in range(len(source))]
    if meta["source_episode"] not in ids:
        raise InputError(f"no source episode {meta['source_episode']!r} any more", inputs["source"])
    out = Path(out) if out else run / "views" / f"{episode_id}.rrd"
    with tempfile.TemporaryDirectory() as scratch:
        spec = SourceSpec(inputs["source"], inputs["from_format"], inputs["calibration"],
                          ids.index(meta["source_episode"]), inputs["urdf"], config, "none", int(meta["seed"]), scratch,
                          {}, 0)
        jobs = SourceJobs(spec)
        try:
            plan = jobs.planner.plan(int(meta["seed"]), int(meta["source_index"]), int(meta["augment_index"]))
            stored = meta["initial_transforms"]
            if any(not np.allclose(plan.initial_transforms[k], stored.get(plan.object_names[j], np.nan), atol=1e-6)
                   for j, k in enumerate(plan.object_ids)):
                raise InputError("drawn again, the episode's plan differs from the one the run made: the source, its "
                                 "calibration or the code changed since", inputs["source"])
            with atomic_output(out, overwrite=True) as tmp:
                _record(rr, jobs, plan, config, augmented, tmp, episode_id)
        finally:
            jobs.close()
    return out


def _record(rr, jobs: SourceJobs, plan, config: RunConfig, augmented, path: Path, episode_id: str) -> None:
    from r2rdreamer.projection.video import ControlVideo

    rec = rr.RecordingStream("r2rdreamer_view", recording_id=episode_id)
    rec.save(str(path))
    scene, robot = jobs.scene, jobs.planner.robot
    names = {k: plan.object_names[j] for j, k in enumerate(plan.object_ids)}
    rec.log("world/source_ee_path", rr.LineStrips3D([jobs.source.states[:, :3, 3]], colors=[(120, 120, 120)]),
            static=True)
    rec.log("world/edited_ee_path", rr.LineStrips3D([plan.states[:, :3, 3]], colors=[(230, 120, 0)]), static=True)
    target = plan.camera.resized(config.output.size)
    cameras = (("source_camera", scene.camera.K, scene.camera.T_world_cam[0], scene.camera.image_size),
               ("target_camera", target.K, target.T_world_cam, target.size))
    for name, K, T, (w, h) in cameras:
        K, T = np.asarray(K), np.asarray(T)
        rec.log(f"world/{name}", _pose(rr, T), static=True)
        rec.log(f"world/{name}", rr.Pinhole(image_from_camera=K, width=w, height=h,
                                            camera_xyz=rr.ViewCoordinates.RDF), static=True)
    video = ControlVideo(scene, target, config.projection)
    completed = augmented.cameras[scene.camera.name].rgb
    for t, edit in enumerate(frame_edits(plan)):
        rec.set_time("frame", sequence=t)
        for j, k in enumerate(plan.object_ids):
            points = scene.objects(edit.t).get(k)
            if points is None or not len(points.points):
                continue
            p, c = _thin(points.points, points.colors)
            T = plan.object_transforms[t, j]
            rec.log(f"world/source/{names[k]}", rr.Points3D(p, colors=c, radii=0.002))
            rec.log(f"world/edited/{names[k]}", rr.Points3D(p @ T[:3, :3].T + T[:3, 3], colors=c, radii=0.002))
        arm, _ = _thin(robot.surface_points(edit.joint_positions, edit.gripper).points)
        rec.log("world/arm", rr.Points3D(arm, colors=[(200, 200, 210)], radii=0.002))
        rec.log("world/edited_ee", rr.Points3D([plan.states[t, :3, 3]], colors=[(230, 120, 0)], radii=0.01))
        frame = video.frame(edit)
        rec.log("images/control", rr.Image(frame.rgb))
        rec.log("images/holes", rr.Image((frame.unknown * 255).astype(np.uint8)))
        rec.log("images/completed", rr.Image(np.asarray(completed[t])))
    rec.flush()
    rec.disconnect()

"""One source episode's augmentation as independent jobs, in this process or in worker processes.

Job ``i`` plans co-edit ``(seed, source_index, i)``, renders it, commits the episode to the run's
staging, (for the first few) writes its preview, and records its result (attempts,
rejections, placement) next to it: a job with a record is done, also across a resume. A job depends on its indices alone, so the
staged files are identical for any number of workers. Each worker opens the dataset and
prepares the source itself (the ``SourceSpec`` travels, not the frames), or takes a
``PreparedSource`` made once elsewhere (``augment.distributed``: through Ray's object store).
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import socket
import time
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from r2rdreamer.completion.registry import completion_from_config
from r2rdreamer.utils.parallel import one_thread_per_worker, single_threaded
from r2rdreamer.augment.config import RunConfig
from r2rdreamer.editing.sampling import PlanFailure, Planner
from r2rdreamer.editing.source import EditSource
from r2rdreamer.io import open_source
from r2rdreamer.augment.render import StageTimes, augmented_id, render_plan
from r2rdreamer.augment.previews import write_preview
from r2rdreamer.robot.model import robot_model
from r2rdreamer.augment.rundir import RunDir
from r2rdreamer.scene.cache import ObjectCache
from r2rdreamer.scene.source import PreparedScene, SourceScene


@dataclass(frozen=True)
class SourceSpec:
    """Everything a process needs to augment one source episode."""

    dataset: str
    from_format: str | None
    calibration: str | None
    index: int
    urdf: str | None
    config: RunConfig
    completion: str
    seed: int
    run_root: str
    run_key: dict[str, Any]
    previews: int  # jobs with augment_index below this write a preview


@dataclass
class JobResult:
    augment_index: int
    episode_id: str | None  # None: no feasible plan
    attempts: int
    rejections: dict[str, int]
    placement: dict[str, list] = field(default_factory=dict)  # object name -> initial transform
    seconds: Counter = field(default_factory=Counter)
    pivots: dict[str, list] = field(default_factory=dict)  # object name -> source centre (placement map)
    table: tuple[float, float, float, float] | None = None
    source: str = ""  # the source episode id (set by the caller)
    details: dict[str, int] = field(default_factory=dict)  # "reason: detail" -> rejected candidates
    node: str = ""  # the machine (host name, or Ray node id) that ran the job
    warnings: list[str] = field(default_factory=list)  # about the source (e.g. look-alikes with no order rule)

    def to_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "seconds": dict(self.seconds),
                "table": None if self.table is None else list(self.table)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "JobResult":
        table = data.get("table")
        return cls(**{**data, "seconds": Counter(data.get("seconds", {})),
                      "table": None if table is None else tuple(table)})


@dataclass(frozen=True)
class PreparedSource:
    """What preparing a source episode computes once (picklable): the scene's fused background
    and arm colours, the parsed demo, and the seconds it took per stage."""

    scene: PreparedScene
    source: EditSource
    seconds: dict[str, float]


class SourceJobs:
    """A prepared source episode: lifted, parsed, ready to plan and render job after job.
    ``prepared``: what another process prepared for the same ``spec`` (nothing is re-read but
    the frames the jobs project); ``completion``: the backend to use instead of building the
    spec's own (e.g. one that sends the control video to a model loaded elsewhere)."""

    def __init__(self, spec: SourceSpec, prepared: PreparedSource | None = None, completion=None) -> None:
        self.spec, self.times = spec, StageTimes()
        cfg = spec.config
        t0 = time.perf_counter()
        self.episode = open_source(Path(spec.dataset), spec.from_format, spec.calibration).episode(spec.index)
        robot = robot_model(self.episode.robot.description, spec.urdf)
        self.run = RunDir(Path(spec.run_root), spec.run_key, cfg.output.format, cfg.output.crf)
        self.cache = ObjectCache(self.run.scratch)
        self.scene = SourceScene(self.episode, robot, cfg.camera, fuse_environment=cfg.fuse_background,
                                 cache=self.cache)
        if prepared is None:
            self.scene.prepare(stride=cfg.prepare_stride)
            t0 = self.times.add("lift", t0)
            self.source = EditSource.from_scene(self.scene, cfg.editing)
            t0 = self.times.add("parse", t0)
        else:
            self.scene.restore(prepared.scene)
            self.source = prepared.source
        self.planner = Planner(self.source, robot, cfg.editing)
        self.times.add("plan", t0)
        self._completion = completion
        self.pivots = {self.source.name(k): p.tolist() for k, p in self.source.pivots.items()}
        self.table = cfg.editing.sampling.table or self.source.table
        self.node = socket.gethostname()
        self.warnings = self.source.order_warnings(cfg.editing.sampling)
        self._setup_reported = prepared is not None  # a restored source's setup is reported by whoever made it

    @property
    def completion(self):
        """The completion backend, built on the first rendered job."""
        if self._completion is None:
            self._completion = completion_from_config(self.spec.completion, self.spec.config.completion)
        return self._completion

    def prepared(self) -> PreparedSource:
        """What this process prepared, for another process's ``SourceJobs(spec, prepared)``."""
        return PreparedSource(self.scene.prepared_state(), self.source, dict(self.times.seconds))

    def report_setup(self, seconds: dict[str, float]) -> None:
        """Report ``seconds`` (the preparation's, made elsewhere) with the next recorded job."""
        self.times = StageTimes(Counter(seconds))
        self._setup_reported = False

    def _record(self, job_id: str, result: JobResult) -> JobResult:
        """Complete the result and record it in the run (after the episode's commit: a job
        with a record is done)."""
        result.pivots, result.table, result.node = self.pivots, self.table, self.node
        result.warnings = list(self.warnings)
        if not self._setup_reported:  # this process's lift / parse time, once
            result.seconds.update(self.times.seconds)
            self._setup_reported = True
        self.run.record(job_id, result.to_dict())
        return result

    def __call__(self, i: int) -> JobResult:
        spec, times = self.spec, StageTimes()
        t0 = time.perf_counter()
        plan = self.planner.plan(spec.seed, spec.index, i)
        t0 = times.add("plan", t0)
        ep_id = augmented_id(self.episode.episode_id, i)
        if isinstance(plan, PlanFailure):
            return self._record(ep_id, JobResult(i, None, plan.attempts, plan.rejections, seconds=times.seconds,
                                                 details=plan.details))
        rendered = render_plan(self.scene, plan, self.completion, spec.config, times, ep_id,
                               keep_control=i < spec.previews, store_root=self.run.scratch)
        try:
            t0 = time.perf_counter()
            self.run.commit(rendered.episode, rendered.control)
            t0 = times.add("write", t0)
            if i < spec.previews:
                write_preview(self.run.previews / f"{ep_id}.mp4", self.episode, self.scene.camera.name, plan,
                              rendered.episode, rendered.store, self.episode.fps)
                times.add("previews", t0)
        finally:
            rendered.store.close()
        placement = {plan.object_names[j]: plan.initial_transforms[k].tolist() for j, k in enumerate(plan.object_ids)}
        return self._record(ep_id, JobResult(i, ep_id, plan.attempts, plan.rejections, placement, times.seconds,
                                             details=plan.details))


    def close(self) -> None:
        """Remove this process's scratch files (a worker's go with the run's staging)."""
        self.cache.close()


_jobs: SourceJobs | None = None
_setup_error: BaseException | None = None


def _init(spec: SourceSpec) -> None:
    global _jobs, _setup_error
    single_threaded()
    try:
        _jobs = SourceJobs(spec)
    except Exception as err:  # raised from _run, so it reaches the caller instead of breaking the pool
        _setup_error = err


def _run(i: int) -> JobResult:
    if _setup_error is not None:
        raise _setup_error
    assert _jobs is not None
    return _jobs(i)


def run_jobs(spec: SourceSpec, indices: list[int], workers: int = 1) -> Iterator[JobResult]:
    """Each job's result, in index order."""
    if not indices:
        return
    if workers <= 1 or len(indices) <= 1:
        jobs = SourceJobs(spec)
        try:
            for i in indices:
                yield jobs(i)
        finally:
            jobs.close()
        return
    ctx = mp.get_context("spawn")  # no forked copies of threaded libraries
    with one_thread_per_worker(), ProcessPoolExecutor(min(workers, len(indices)), mp_context=ctx, initializer=_init,
                                                      initargs=(spec,)) as pool:
        yield from pool.map(_run, indices)

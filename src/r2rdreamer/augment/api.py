"""``augment``: the library entry point of the whole pipeline, which the ``augment`` command
and ``demo`` call (the benchmarks run the command, to record and time it as a user runs it).

    from r2rdreamer.augment import augment
    result = augment("source_dataset", "run_dir", num=200, seed=0, workers=2)
    result.report["produced"], result.dataset
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from r2rdreamer import __version__
from r2rdreamer.augment.config import RunConfig
from r2rdreamer.augment.html import write_html_report
from r2rdreamer.augment.limits import check_disk, check_out_path, check_size, max_workers
from r2rdreamer.augment.jobs import JobResult, SourceSpec, run_jobs
from r2rdreamer.augment.render import augmented_id, check_source
from r2rdreamer.augment.report import check_produced, run_report
from r2rdreamer.augment.rundir import RunDir
from r2rdreamer.completion.registry import check_completion
from r2rdreamer.core.errors import InputError, input_context
from r2rdreamer.core.mapping import to_mapping
from r2rdreamer.io import open_source
from r2rdreamer.utils.plots import placement_map


@dataclass(frozen=True)
class AugmentResult:
    """What a run left in its directory: ``report`` (``augment_report.json``'s content), the
    ``dataset`` folder, ``previews`` and ``report_path``; ``reused``: the directory already held
    this run's finished output and nothing was recomputed; ``seconds``: this call's wall time."""

    report: dict[str, Any]
    root: Path
    dataset: Path
    previews: Path
    report_path: Path
    reused: bool
    seconds: float


def calibration_warnings(episode, config: RunConfig, where: str, urdf) -> list[str]:
    """A warning when the arm's measured depth says the stated camera calibration is off."""
    from r2rdreamer.perception.calibrate import WARN_RESIDUAL_M, arm_residual
    from r2rdreamer.robot.model import robot_model

    camera = config.camera or next(iter(episode.cameras))
    residual = arm_residual(episode, robot_model(episode.robot.description, urdf), camera)
    if residual is None or residual <= WARN_RESIDUAL_M:
        return []
    return [f"{where}: cameras.{camera}: the arm's depth is {1000 * residual:.1f} mm from its model at the stated "
            f"calibration (well calibrated: under {1000 * WARN_RESIDUAL_M:.0f} mm); edits will be misplaced. Run "
            f"`r2rdreamer calibrate {where} --out CALIB.yaml` and pass --calibration CALIB.yaml"]


def source_warnings(summary: dict[str, Any], src: Path) -> list[str]:
    """The jobs' warnings about their source episodes (``run_report``'s ``per_source``), a line
    each, naming the episode: e.g. look-alike objects an edit may swap with no order rule."""
    return [f"{src}: episode {episode}: {line}" for episode, s in summary["per_source"].items()
            for line in s.get("warnings", ())]


def augment(src: str | Path, out: str | Path, num: int = 10, seed: int = 0, config: RunConfig | None = None,
            completion: str = "classical", workers: int = 1, episodes: Sequence[int] | None = None,
            from_format: str | None = None, calibration: str | Path | None = None, urdf: str | Path | None = None,
            prompts: str | Path | None = None, progress: bool = False,
            warn: Callable[[str], None] = lambda text: print(f"warning: {text}", file=sys.stderr),
            ray: str | None = None) -> AugmentResult:
    """Augment every source episode of ``src`` (or those in ``episodes``) into ``num`` edited
    demos each, written to the run directory ``out`` (``dataset/``, ``previews/``,
    ``augment_report.json``; see ``RunDir``).

    Args:
        config: the run config (default ``RunConfig()``); completion: ``classical``, ``none``
            or ``wan`` (its checkpoint in ``config.completion.wan.checkpoint``).
        workers: processes; the output is the same for any number.
        from_format, calibration: how to read ``src`` (format; a calibration file that
            overrides the dataset's); urdf: the arm's URDF when the dataset's path is not valid.
        prompts: segment the source first from this prompts file (the flow tracker).
        progress: a progress bar on stderr; warn: where warnings go (default stderr), e.g. a
            stated camera calibration the arm's measured depth disagrees with.
        ray: run the jobs on a Ray cluster instead of local processes (``workers`` is then
            ignored): ``auto`` (a running cluster, else a local one) or its address
            (``augment.distributed``); ``out`` must be on storage every node reaches.

    Every bad source episode, bad backend or bad argument is refused before anything is written
    (``InputError``). An interrupted run is resumed by calling again with the same arguments.
    """
    src, out = Path(src), Path(out)
    config = config or RunConfig()
    if num < 1:
        raise InputError("must be at least 1", "--num")
    if not 1 <= workers <= max_workers():
        raise InputError(f"must be in 1..{max_workers()} (four processes per CPU core of this machine)", "--workers")
    if ray is not None:
        from r2rdreamer.augment.distributed import check_address

        check_address(ray)
    return _augment(src, out, num, seed, config, completion, workers, episodes, from_format, calibration, urdf,
                    prompts, progress, warn, ray)


def _job_runner(address: str | None, completion: str, workers: int,
                stack: ExitStack) -> Callable[[SourceSpec, list[int]], Any]:
    """How the jobs of one source run: local processes, or Ray tasks at ``address`` (connected
    here, disconnected when ``stack`` closes; the completion model in actors, one per GPU, when
    it is a learned one)."""
    if address is None:
        return lambda spec, todo: run_jobs(spec, todo, workers)
    import ray

    from r2rdreamer.augment.distributed import connect, run_jobs_ray, shutdown

    if connect(address):
        stack.callback(shutdown)
    actors, gpus = 0, 0.0
    if completion == "wan":  # loaded once per GPU (or once on a CPU-only cluster), not per task
        n = int(ray.cluster_resources().get("GPU", 0))
        actors, gpus = (n, 1.0) if n else (1, 0.0)
    return lambda spec, todo: run_jobs_ray(spec, todo, actors, gpus)


def _augment(src, out, num, seed, config, completion, workers, episodes, from_format, calibration, urdf, prompts,
             progress, warn, ray_address: str | None) -> AugmentResult:
    check_completion(completion, config.completion)
    check_out_path(out, src)
    check_size(config.output.size)
    calibration = Path(calibration) if calibration else None
    reader = open_source(src, from_format, calibration)
    key_source: dict[str, Any] = {"source": str(src.resolve())}
    masked = None
    if prompts is not None:  # the source gets its masks first, next to the run directory
        from r2rdreamer.perception.dataset import segment_dataset

        prompts = Path(prompts)
        key_source["prompts"] = hashlib.sha256(prompts.read_bytes()).hexdigest() if prompts.is_file() else ""
        masked = out.parent / f".{out.name}.source-{key_source['prompts'][:12]}"
        src = segment_dataset(src, reader, prompts, masked, quiet=not progress)
        from_format = None
        reader = open_source(src, None, calibration)
    indices = list(range(len(reader))) if episodes is None else list(episodes)
    bad = [i for i in indices if not 0 <= i < len(reader)]
    if bad:
        raise InputError(f"episode {bad[0]} out of range (the dataset has {len(reader)})", "--episodes")
    frames, first = 0, None
    for i in indices:  # every bad source is reported before anything is written
        ep = reader.episode(i)
        check_source(ep, config, f"{src}: episode {i}")
        frames, first = max(frames, ep.num_frames), first or ep
    key = {**key_source, "episodes": indices, "num": num, "seed": seed, "completion": completion,
           "config": config.digest(), "tool_version": __version__}
    run = RunDir(out, key, config.output.format)
    if first is not None and not run.finished():  # a finished run is handed back without new space
        cam = first.cameras[config.camera or next(iter(first.cameras))]
        demos = num * len(indices)
        check_disk(out, frames, tuple(config.output.size or cam.image_size), demos,
                   1 if ray_address is not None else min(workers, demos), config.output.save_control)
    notes = calibration_warnings(first, config, str(src), urdf) if first is not None else []
    for note in notes:
        warn(note)
    t_start = time.perf_counter()

    def result(report: dict[str, Any], reused: bool) -> AugmentResult:
        return AugmentResult(report, run.root, run.dataset, run.previews, run.report, reused,
                             round(time.perf_counter() - t_start, 1))

    if not run.open():
        report = run.finished_report()
        for note in report.get("warnings", ()):  # the same warnings as when it ran
            if note not in notes:
                warn(note)
        check_produced(report, run)
        return result(report, True)
    with ExitStack() as stack:
        run_source = _job_runner(ray_address, completion, workers, stack)
        make_spec = functools.partial(SourceSpec, str(src), from_format, str(calibration) if calibration else None,
                                      urdf=str(urdf) if urdf else None, config=config, completion=completion,
                                      seed=seed, run_root=str(out), run_key=run.key)
        results = _run_sources(run, run_source, make_spec, reader, indices, num, config.output.previews, src, progress)
    summary = run_report(results, "ray" if ray_address is not None else workers, config.output.format, completion,
                         config.digest())
    sourced = source_warnings(summary, src)
    for note in sourced:
        warn(note)
    report = {**summary, "warnings": notes + sourced,
              # what re-plans an episode (r2rdreamer view): the whole config and how the source was read
              "config_mapping": to_mapping(config),
              "inputs": {"source": str(Path(src).resolve()), "from_format": from_format,
                         "calibration": str(Path(calibration).resolve()) if calibration else None,
                         "urdf": str(Path(urdf).resolve()) if urdf else None, "prompts": prompts is not None}}
    run.finish(report["episodes"], report)
    write_html_report(run.root)  # before the check: a run that produced nothing shows why
    check_produced(report, run)
    if masked is not None:
        shutil.rmtree(masked, ignore_errors=True)  # the masked source is rebuilt from the prompts if asked again
    return result(report, False)


def _run_sources(run: RunDir, run_source, make_spec, reader, indices: list[int], num: int, previews: int, src: Path,
                 progress: bool) -> list[JobResult]:
    """Run every source's missing jobs; returns every job's result (this call's and those an
    interrupted call finished), in source and augment-index order."""
    results: list[JobResult] = []
    with tqdm(total=len(indices) * num, unit="demo", disable=not progress, file=sys.stderr) as bar:
        attempts = 0
        for index in indices:
            ep_id = reader.episode(index).episode_id
            todo = [i for i in range(num) if run.recorded(augmented_id(ep_id, i)) is None]
            bar.update(num - len(todo))
            spec = make_spec(index=index, previews=max(0, previews - sum(r.episode_id is not None for r in results)))
            with input_context(f"{src}: episode {ep_id}"):
                for r in run_source(spec, todo):
                    attempts += r.attempts
                    bar.update(1)
                    bar.set_postfix(attempts=attempts)
            records = [run.recorded(augmented_id(ep_id, i)) for i in range(num)]
            if None in records:  # a job ran but its record is not here
                raise InputError(f"job {records.index(None)}'s record is missing from {run.staging}: with --ray, the "
                                 "run directory must be on storage every node reaches at the same path", "--out")
            done = [JobResult.from_dict(r) for r in records]
            placements = [r.placement for r in done if r.episode_id is not None]
            if placements:
                placement_map(run.previews / f"placements_{ep_id}.png", done[0].pivots, placements, done[0].table)
            results += [dataclasses.replace(r, source=ep_id) for r in done]
    return results

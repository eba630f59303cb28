"""Augment jobs on a Ray cluster (``augment --ray [ADDRESS]``).

One Ray task prepares the source episode (lift, fuse, parse) once; its ``PreparedSource``
stays in Ray's object store, and every job task takes it from there. A job task is one
augmented episode (plan, project, complete, commit to the run's staging, record), the same
``SourceJobs`` call a local worker makes, so a job's output depends on its indices alone and
the merged dataset has the same bytes for any placement. A worker process keeps the source it
restored for the next job of the same source. A task whose worker or node dies is run again
(``RETRIES``); a job that raises is not. With ``--completion wan`` the model is loaded once per
``CompletionActor`` (one GPU each by default) and the job tasks send it their control videos.

``plan --ray`` draws one source's plans the same way, one task per plan (``plan_many_ray``).

The run directory must be on storage that every node reaches at the same path (the job tasks
write their episodes and records there; the driver merges). Ray itself is an optional extra:
``pip install -e '.[ray]'``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import socket
from collections.abc import Iterator

from r2rdreamer.augment.jobs import JobResult, PreparedSource, SourceJobs, SourceSpec
from r2rdreamer.completion.base import Completion
from r2rdreamer.core.errors import InputError

RETRIES = 3  # runs of a task whose worker process or node died
CONNECT_TIMEOUT_S = 5.0


def check_address(address: str | None) -> None:
    """Refuse, before anything is written, a Ray that is not installed or an address nothing
    answers at (``InputError`` naming ``--ray``)."""
    if importlib.util.find_spec("ray") is None:
        raise InputError("needs Ray: pip install -e '.[ray]'", "--ray")
    if address not in (None, "auto"):
        _check_reachable(address)


def connect(address: str | None) -> bool:
    """Connect this process to Ray: ``address`` ``auto`` (or None) finds a running cluster
    (``RAY_ADDRESS`` or one started on this machine with ``ray start --head``) and starts a
    local one when there is none; ``HOST:PORT`` or ``ray://HOST:PORT`` must answer. Already
    connected: nothing changes. Returns whether this call connected (then ``shutdown`` after).
    A bad address or a missing Ray is an ``InputError`` naming ``--ray``."""
    check_address(address)
    import ray

    address = address or "auto"
    if ray.is_initialized():
        return False
    try:
        if address == "auto":
            try:
                ray.init(address="auto", logging_level="ERROR", log_to_driver=False)
            except ConnectionError:  # no cluster running: a local one
                ray.init(logging_level="ERROR", log_to_driver=False)
        else:
            ray.init(address=address, logging_level="ERROR", log_to_driver=False)
    except (ConnectionError, ValueError, RuntimeError) as err:
        raise InputError(f"cannot connect to Ray at {address!r}: {str(err).splitlines()[0]}", "--ray") from None
    return True


def _check_reachable(address: str) -> None:
    """Refuse quickly an address nothing listens on (Ray itself retries for a long time)."""
    hostport = address.removeprefix("ray://")
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise InputError(f"{address!r} is not auto, HOST:PORT or ray://HOST:PORT", "--ray")
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as err:
        raise InputError(f"nothing answers at {hostport} ({err.strerror or err})", "--ray") from None


def _node() -> str:
    import ray

    return f"{socket.gethostname()}:{ray.get_runtime_context().get_node_id()[:8]}"


def _prepare(spec: SourceSpec) -> PreparedSource:
    from r2rdreamer.utils.parallel import single_threaded

    single_threaded()
    jobs = SourceJobs(spec)
    try:
        return jobs.prepared()
    finally:
        jobs.close()


_restored: dict[str, SourceJobs] = {}  # in a worker process: the source it restored last


def _key(spec: SourceSpec) -> str:
    return hashlib.sha256(repr(spec).encode()).hexdigest()


def _job(spec: SourceSpec, prepared: PreparedSource, index: int, report_setup: bool, completer) -> JobResult:
    from r2rdreamer.utils.parallel import single_threaded

    key = _key(spec)
    jobs = _restored.get(key)
    if jobs is None:
        single_threaded()
        for old in _restored.values():
            old.close()
        _restored.clear()
        completion = None if completer is None else RemoteCompletion(completer)
        jobs = _restored[key] = SourceJobs(spec, prepared, completion)
        jobs.node = _node()
    if report_setup:
        jobs.report_setup(prepared.seconds)
    return jobs(index)


class CompletionActor:
    """A completion backend loaded once (e.g. Wan on one GPU) that completes whole control
    videos sent to it."""

    def __init__(self, spec: SourceSpec) -> None:
        from r2rdreamer.completion.registry import completion_from_config

        self.backend = completion_from_config(spec.completion, spec.config.completion)

    def name(self) -> str:
        return self.backend.name

    def complete(self, frames: list, context) -> list:
        return list(self.backend.complete(iter(frames), context))


class RemoteCompletion(Completion):
    """A job task's completion backend: the whole control video goes to one of the actors
    (picked by the episode's seed), the completed frames come back."""

    def __init__(self, actors: list) -> None:
        import ray

        self.actors = actors
        self.name = ray.get(actors[0].name.remote())

    def complete(self, frames, context):
        import ray

        frames = list(frames)  # one episode's control frames at the output size
        actor = self.actors[context.seed % len(self.actors)]
        yield from ray.get(actor.complete.remote(frames, context))


_planners: dict[str, object] = {}  # in a worker process: the planner of the last plan run's source


def _plan(key: str, init: tuple, job: tuple[int, int, int]):
    from r2rdreamer.editing.sampling import Planner
    from r2rdreamer.utils.parallel import single_threaded

    planner = _planners.get(key)
    if planner is None:
        single_threaded()
        _planners.clear()
        planner = _planners[key] = Planner(*init)
    return planner.plan(*job)


def plan_many_ray(source, robot, config, seed: int, source_index: int, num: int) -> list:
    """``editing.session.plan_many`` as Ray tasks (``connect`` first): plans
    ``augment_index = 0..num-1`` of one source, in order, with the same values as a local run
    (each plan is a function of its indices). The ``EditSource`` goes to the object store once;
    a worker process builds its ``Planner`` once per call."""
    import uuid

    import ray

    init = ray.put((source, robot, config))
    key = uuid.uuid4().hex  # names this call's planner in the workers; no effect on the plans
    remote_plan = ray.remote(num_cpus=1, max_retries=RETRIES)(_plan)
    refs = [remote_plan.remote(key, init, (seed, source_index, i)) for i in range(num)]
    try:
        return ray.get(refs)
    except BaseException as err:
        for ref in refs:
            ray.cancel(ref, force=True)
        if isinstance(err, ray.exceptions.RayTaskError):
            raise _unwrap(err) from None
        raise


def _unwrap(err: BaseException) -> BaseException:
    cause = getattr(err, "cause", None)
    return cause if isinstance(cause, BaseException) else err


def run_jobs_ray(spec: SourceSpec, indices: list[int], completion_actors: int = 0,
                 completion_gpus: float = 1.0) -> Iterator[JobResult]:
    """Each job's result, as the tasks finish (``connect`` first). ``completion_actors`` > 0:
    that many ``CompletionActor`` s with ``completion_gpus`` each do the completion."""
    import ray

    if not indices:
        return
    remote_prepare = ray.remote(num_cpus=1, max_retries=RETRIES)(_prepare)
    remote_job = ray.remote(num_cpus=1, max_retries=RETRIES)(_job)
    actors = []
    if completion_actors:
        actor_class = ray.remote(num_cpus=0, num_gpus=completion_gpus, max_restarts=RETRIES,
                                 max_task_retries=RETRIES)(CompletionActor)
        actors = [actor_class.remote(spec) for _ in range(completion_actors)]
    prepared = remote_prepare.remote(spec)
    pending = [remote_job.remote(spec, prepared, i, i == indices[0], actors or None) for i in indices]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            try:
                result = ray.get(done[0])
            except ray.exceptions.RayTaskError as err:
                raise _unwrap(err) from None
            yield result
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        for actor in actors:
            ray.kill(actor)


def shutdown() -> None:
    """Disconnect (a local cluster this process started stops with it)."""
    import ray

    ray.shutdown()

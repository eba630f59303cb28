"""``augment --ray`` on a two-node Ray cluster started on this machine (Ray's own
``cluster_utils.Cluster``, one CPU per node): the same bytes as local processes, a killed driver
resumed and a killed worker retried, per-node accounting, and a bad address refused."""

import json
import os
import signal
import subprocess
import threading
import time

import pytest
from _helpers import data_hashes, kill_at

from r2rdreamer.cli import main
from r2rdreamer.io import open_dataset

ray = pytest.importorskip("ray", reason="Ray is the optional extra '.[ray]' (make test installs it)")


@pytest.fixture(scope="module")
def cluster():
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    c.add_node(num_cpus=1)
    ray.init(address=c.address, logging_level="ERROR", log_to_driver=False)
    try:
        yield c
    finally:
        ray.shutdown()
        c.shutdown()


def _augment(source, out, cluster, *extra):
    return main(["augment", str(source), "--out", str(out), "--num", "2", "--seed", "1", "--previews", "1",
                 "--quiet", "--ray", cluster.address, *extra])


def test_ray_gives_the_bytes_of_local_processes_and_says_which_node_made_what(source, run, cluster, tmp_path):
    out = tmp_path / "ray"
    assert _augment(source, out, cluster) == 0
    assert data_hashes(out / "dataset") == data_hashes(run / "dataset")
    report = json.loads((out / "augment_report.json").read_text())
    assert report["workers"] == "ray" and report["produced"] == 2
    nodes = report["per_node"]
    assert sum(n["jobs"] for n in nodes.values()) == 2
    assert sorted(e for n in nodes.values() for e in n["episodes"]) == ["e_aug0000", "e_aug0001"]
    assert all(n["seconds"]["project"] > 0 for n in nodes.values())
    ids = {n.split(":")[1] for n in nodes}
    assert ids <= {n["NodeID"][:8] for n in ray.nodes()}
    # the source is prepared once (one lift), not once per job or per node
    assert sum("lift" in n["seconds"] for n in nodes.values()) == 1


def _pids(title: str) -> list[int]:
    """Processes whose title Ray set to ``title`` (what a worker is running)."""
    out = subprocess.run(["pgrep", "-f", title], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _running_job_pids() -> list[int]:
    return _pids("ray::_job")


def _no_job_running(timeout: float = 60.0) -> None:
    """Wait until no Ray worker is running a job (a killed driver's jobs are ended by Ray)."""
    deadline = time.monotonic() + timeout
    while _running_job_pids() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _running_job_pids(), "the killed driver's jobs outlived it"


def test_a_killed_driver_is_resumed_and_a_killed_worker_retried_each_episode_once(source, run, cluster, tmp_path):
    """SIGKILL the driver process (its group; the cluster's workers are not in it) once an
    episode is staged; the same command resumes, and SIGKILL of the worker running the remaining
    job midway makes Ray retry it: the run has each episode once, with a local run's bytes."""
    out = tmp_path / "killed"
    argv = ["augment", str(source), "--out", str(out), "--num", "2", "--seed", "1", "--previews", "1", "--quiet",
            "--ray", cluster.address]
    kill_at(argv, out)  # the driver's group only: the cluster's workers are not in it
    _no_job_running()
    killed: list[int] = []

    def kill_one_job_midway():
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and not killed:
            if _running_job_pids():
                time.sleep(1.0)  # inside the job: planning or projecting
                pids = _running_job_pids()
                if pids:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one_job_midway)
    killer.start()
    try:
        assert _augment(source, out, cluster) == 0  # the same command line, in this process
    finally:
        killer.join()
    assert killed, "no job was running to kill"
    reader = open_dataset(out / "dataset")
    assert [reader.episode(i).episode_id for i in range(len(reader))] == ["e_aug0000", "e_aug0001"]
    assert data_hashes(out / "dataset") == data_hashes(run / "dataset")
    assert not [q.name for q in out.glob(".*")], "a killed run's temporary files outlived the re-run"


def test_a_bad_ray_address_exits_2_with_one_line_and_writes_nothing(source, tmp_path, capsys):
    out = tmp_path / "nowhere"
    for address, says in (("127.0.0.1:1", "nothing answers at 127.0.0.1:1"), ("no-port", "is not auto, HOST:PORT")):
        capsys.readouterr()
        assert main(["augment", str(source), "--out", str(out), "--num", "1", "--quiet", "--ray", address]) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and "--ray" in err and len(err.splitlines()) == 1, err
        assert not out.exists()


def test_plan_on_ray_draws_the_plans_of_a_local_run(source, cluster, tmp_path, capsys, monkeypatch):
    local, remote = tmp_path / "local.json", tmp_path / "ray.json"
    assert main(["plan", str(source), "--num", "3", "--seed", "1", "--out", str(local)]) == 0

    def local_planning(*args, **kwargs):
        raise AssertionError("plan --ray drew its plans in this process")

    monkeypatch.setattr("r2rdreamer.commands.plan.plan_many", local_planning)
    assert main(["plan", str(source), "--num", "3", "--seed", "1", "--out", str(remote), "--ray", cluster.address]) == 0
    plans = json.loads(local.read_text())["plans"]
    assert len(plans) == 3 and not any(p.get("failed") for p in plans)
    assert remote.read_bytes() == local.read_bytes()
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    assert main(["plan", str(source), "--num", "1", "--out", str(bad), "--ray", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "nothing answers at 127.0.0.1:1" in err and len(err.splitlines()) == 1, err
    assert not bad.exists()


def test_the_learned_backend_runs_in_an_actor_loaded_once_with_the_bytes_of_a_local_run(source, cluster, tmp_path):
    from r2rdreamer.completion.wan.checkpoint import build, save

    save(build("small-cpu", overrides={"num_layers": 1, "num_attention_heads": 2, "attention_head_dim": 16,
                                       "ffn_dim": 32}), tmp_path / "ckpt")  # random weights: the path, not quality
    cfg = tmp_path / "wan.yaml"
    cfg.write_text("completion:\n  wan:\n    steps: 1\n")
    args = ["--completion", "wan", "--completion-checkpoint", str(tmp_path / "ckpt"), "--config", str(cfg)]
    local = tmp_path / "local"
    assert main(["augment", str(source), "--out", str(local), "--num", "2", "--seed", "1", "--previews", "1",
                 "--quiet", *args]) == 0
    seen: set[int] = set()
    done = threading.Event()

    def watch():
        while not done.is_set():
            seen.update(_pids("ray::CompletionActor"))
            time.sleep(0.05)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        assert _augment(source, tmp_path / "ray", cluster, *args) == 0
    finally:
        done.set()
        watcher.join()
    assert data_hashes(tmp_path / "ray" / "dataset") == data_hashes(local / "dataset")
    episode = open_dataset(tmp_path / "ray" / "dataset").episode(0)
    assert episode.provenance.extra["augment"]["completion"] == "wan"
    assert len(seen) == 1, seen  # one actor held the model (no GPU in this cluster: one in all)

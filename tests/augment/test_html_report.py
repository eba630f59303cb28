"""``RUN/report.html``: written by every run, rebuilt by ``r2rdreamer report``, and opened in
headless Chromium: no console error, every video playable, a screenshot written."""

import json
import os
import shutil
import signal
import subprocess

import pytest

from r2rdreamer.cli import main

BROWSERS = ("chromium", "chromium-browser", "google-chrome")


def _browser() -> str:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no Chromium here (Debian: apt-get install chromium; `make test` installs it where it can)")


def _ordinary_scheduling() -> None:
    """In the browser's process: the default time-sharing policy, whatever the test process
    runs under (a real-time parent would hand Chromium's busy loops the whole core)."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def _headless(page, profile, *flags: str) -> subprocess.CompletedProcess:
    """Run headless Chromium on ``page`` with its own profile folder, in its own process group:
    on a timeout the whole group is killed, so no renderer outlives the test holding its pipes."""
    args = [_browser(), "--headless=new", "--no-sandbox", "--disable-gpu", "--mute-audio", "--no-first-run",
            f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", "--virtual-time-budget=15000", *flags,
            page.as_uri()]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_ordinary_scheduling)
    try:
        out, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("headless Chromium did not finish in 120 s")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # helpers (zygotes, crash handler) left behind
        except ProcessLookupError:
            pass
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


def test_every_run_writes_a_report_page_with_its_summary_map_and_previews(run):
    page = (run / "report.html").read_text()
    report = json.loads((run / "augment_report.json").read_text())
    assert f"<td>produced</td><td>{report['produced']}</td>" in page
    assert "data:image/png;base64," in page  # the placement map, embedded
    assert page.count("<video") == len(list((run / "previews").glob("*_aug*.mp4"))) == 1
    for episode in report["episodes"]:
        assert f"<h3>{episode}</h3>" in page
        for name in report["placements"][episode]:
            assert f"<td>{name}</td>" in page


def test_the_page_loads_in_chromium_without_console_errors_and_its_videos_play(run, tmp_path):
    page = tmp_path / "run"
    shutil.copytree(run, page)
    done = _headless(page / "report.html", tmp_path / "profile", "--autoplay-policy=no-user-gesture-required",
                     "--dump-dom")
    assert done.returncode == 0, done.stderr[-2000:]
    errors = [line for line in done.stderr.splitlines() if "CONSOLE" in line and ("rror" in line or "Uncaught" in line)]
    assert not errors, errors
    assert 'data-videos-ready="1/1"' in done.stdout, done.stdout[:500]
    shot = tmp_path / "report.png"
    assert _headless(page / "report.html", tmp_path / "profile", f"--screenshot={shot}",
                     "--window-size=1200,1400").returncode == 0
    assert shot.stat().st_size > 10_000


def test_report_rebuilds_the_page_with_replay_verdicts_and_refuses_what_is_not_a_run(run, tmp_path, capsys):
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    report = json.loads((copy / "augment_report.json").read_text())
    replay = tmp_path / "replay.json"
    replay.write_text(json.dumps({"per_episode": [{"episode_id": e, "success": i == 0, "reason": "onion dropped"}
                                                  for i, e in enumerate(report["episodes"])]}))
    assert main(["report", str(copy), "--replay", str(replay)]) == 0
    page = (copy / "report.html").read_text()
    assert "replay: solved" in page and "replay: onion dropped" in page
    assert "1 of 2 episodes solved" in page
    capsys.readouterr()
    for args, says in (([str(tmp_path)], "is not an augment run"),
                       ([str(copy), "--replay", str(copy / "augment_report.json")], "not a `sim replay` report")):
        before = (copy / "report.html").read_bytes()
        assert main(["report", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and len(err.splitlines()) == 1, err
        assert (copy / "report.html").read_bytes() == before and not (tmp_path / "report.html").exists()

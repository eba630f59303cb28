"""Committed cell summaries: a round trip, damaged ones refused naming the file and field, and
those of an earlier task revision or of another policy setting left out."""

import json

import pytest

from r2rdreamer.core.errors import InputError
from r2rdreamer.policy.cells import CellSummary, current_cells, read_cells


def _summary(**kw) -> CellSummary:
    report = {"device": "cpu", "per_trial": [
        {"index": 0, "success": True, "reason": "solved", "steps": 120, "moved": ["pot"], "lifted": ["pot"],
         "stages": ["onion in the pot", "pot on the stove"], "ee_end": [0.4, 0.0, 0.2],
         "first_close": [0.41, 0.12, 0.03], "grasp_error_m": 0.004, "grasp_offset_m": [0.004, 0.0, 0.001]},
        {"index": 1, "success": False, "reason": "pot is not on the stove", "steps": 300, "moved": [], "lifted": [],
         "stages": [], "ee_end": [0.5, 0.1, 0.3]}]}
    run = {"steps": 6000, "epochs": 12.5, "final_loss": 0.041}
    args = dict(seconds=3600.0, train_seconds=3300.0,
                commands=("r2rdreamer sim record --task pot_food --episodes 1 --seed 0", "r2rdreamer policy train x"),
                seeds={"source": 0, "policy": 0, "eval": 0}, finished="2026-12-17 04:00", extra={"coverage": 0.94})
    args.update(kw)
    return CellSummary.from_eval("pot_food", "1+aug", report, run, **args)


def _cell(task: str, cell: str, wins: int, **extra) -> CellSummary:
    """A 32-trial summary of ``cell`` on ``task`` that solves its first ``wins`` trials."""
    report = {"device": "cpu", "per_trial": [{"index": i, "success": i < wins, "reason": "r", "steps": 1}
                                             for i in range(32)]}
    return CellSummary.from_eval(task, cell, report, {"steps": 1, "epochs": 1.0, "final_loss": 0.1},
                                 seconds=1.0, train_seconds=1.0, commands=("c",), seeds={"policy": 0},
                                 finished="2026-12-24 07:00", extra=extra)


def test_a_cell_summary_round_trips_through_its_file(tmp_path):
    s = _summary()
    assert (s.trials, s.successes, s.epochs, s.device) == (2, 1, 12.5, "cpu")
    assert "ee_end" not in s.outcomes[0]  # only what a table needs
    assert s.outcomes[0]["first_close"] == [0.41, 0.12, 0.03] and s.outcomes[1]["first_close"] is None
    path = s.write(tmp_path / "cells" / "pot_food_1+aug.json")
    assert CellSummary.read(path) == s
    assert not list(path.parent.glob(".*"))  # no temporary left
    assert read_cells(tmp_path / "cells") == {("pot_food", "1+aug"): s}
    assert read_cells(tmp_path / "missing") == {}


def test_a_damaged_cell_summary_names_its_file_and_field(tmp_path):
    path = _summary().write(tmp_path / "c.json")
    data = json.loads(path.read_text())
    for change, message in [({"successes": 2}, "successes is 2 but 1 outcomes succeed"),
                            ({"steps": "many"}, "steps: must be a number"),
                            ({"colour": 1}, "unknown key 'colour'")]:
        path.write_text(json.dumps({**data, **change}))
        with pytest.raises(InputError, match=message) as err:
            CellSummary.read(path)
        assert str(err.value).startswith(str(path))
    path.write_text("{")
    with pytest.raises(InputError, match="cannot read a cell summary"):
        CellSummary.read(path)


def test_a_cell_of_an_earlier_task_revision_is_left_out_and_said_so():
    old = _summary()  # recorded before revisions: revision 1
    new = _summary(extra={"coverage": 0.94, "task_revision": 2})
    cells = {("pot_food", "1+aug"): old}
    assert current_cells(cells, lambda task: 1) == (cells, [])
    keep, stale = current_cells(cells, lambda task: 2)
    assert keep == {} and stale == ["pot_food 1+aug: left out, recorded under task revision 1 (now 2); run it again"]
    assert current_cells({("pot_food", "1+aug"): new}, lambda task: 2)[0] == {("pot_food", "1+aug"): new}


def test_a_cell_of_another_policy_setting_is_left_out_and_said_so():
    mine = _summary(extra={"setting": "long64"})
    other = _summary(extra={"setting": "lean64"})
    unnamed = _summary()
    assert current_cells({("pot_food", "1+aug"): mine}, lambda task: 1, "long64")[0] == {("pot_food", "1+aug"): mine}
    for s, name in [(other, "'lean64'"), (unnamed, "None")]:
        keep, stale = current_cells({("pot_food", "1+aug"): s}, lambda task: 1, "long64")
        assert keep == {} and stale == [f"pot_food 1+aug: left out, trained with the policy setting {name}, not 'long64'"]
    assert current_cells({("pot_food", "1+aug"): other}, lambda task: 1)[0] == {("pot_food", "1+aug"): other}


def test_a_cell_of_an_earlier_revision_is_retired_before_it_runs_again(tmp_path):
    from r2rdreamer.policy.cells import retire

    old = _summary(extra={"task_revision": 2}).write(tmp_path / "pot_food_1+aug.json")
    moved = retire(old)
    assert moved == tmp_path / "superseded" / "pot_food_1+aug_rev2.json" and not old.exists()
    assert CellSummary.read(moved).extra["task_revision"] == 2
    assert read_cells(tmp_path) == {}  # the folder's table no longer sees it
    again = _summary(extra={"task_revision": 2}).write(tmp_path / "pot_food_1+aug.json")
    with pytest.raises(InputError, match="already exists"):
        retire(again)
    assert again.exists()  # nothing lost


def test_table1_refuses_to_retire_over_a_superseded_summary_in_one_line(tmp_path):
    """The benchmark exits 2 naming the clash, before anything is recorded or trained."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    cells = tmp_path / "cells"
    stale = _summary(extra={"task_revision": 1, "setting": "long64"}).write(cells / "pot_food_1+aug.json")
    _summary(extra={"task_revision": 1}).write(cells / "superseded" / "pot_food_1+aug_rev1.json")
    done = subprocess.run([sys.executable, str(root / "benchmarks" / "table1.py"), "--out", str(tmp_path / "out"),
                           "--cells-dir", str(cells), "--tasks", "pot_food", "--cells", "1+aug"],
                          capture_output=True, text=True, cwd=root, timeout=120)  # it must stop before any training
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [f"error: {stale}: {cells / 'superseded' / 'pot_food_1+aug_rev1.json'} "
                                                "already exists; move one of the two by hand"]
    assert stale.exists() and not (tmp_path / "out" / "runs").exists() and not (tmp_path / "out" / "data").exists()


def test_table1s_held_out_demos_are_drawn_apart_from_its_training_demos(tmp_path, monkeypatch):
    """``--heldout N``: N workspace demos from ``--seed`` + 1, recorded once, the command logged each time."""
    import argparse
    import importlib
    from pathlib import Path

    import numpy as np

    from r2rdreamer.sim.coverage import dataset_placements
    from r2rdreamer.sim.record import demo_seed
    from r2rdreamer.sim.tasks import make_task, revision_tag

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    table1 = importlib.import_module("table1")
    args = argparse.Namespace(size="64x64", seed=3, heldout=1)
    log: list[str] = []
    path = table1.heldout_data("build_bridge", tmp_path, args, log)
    assert path == tmp_path / "data" / "64x64" / f"{revision_tag('build_bridge')}_heldout1"
    assert len(log) == 1 and "--seed 4" in log[0] and "--placement workspace" in log[0]
    task = make_task("build_bridge")
    held, = dataset_placements(path)

    def drawn(seed: int) -> dict:
        return task.sample_poses(np.random.default_rng(demo_seed(seed, 0, "workspace")), "workspace")

    assert all(np.allclose(held[k], v, atol=1e-6) for k, v in drawn(4).items())
    assert not all(np.allclose(held[k], v, atol=1e-3) for k, v in drawn(3).items())  # the training demos' draw
    again: list[str] = []
    assert table1.heldout_data("build_bridge", tmp_path, args, again) == path and again == log  # not recorded twice


def test_table1_refuses_a_setting_that_stops_on_held_out_demos_without_them(tmp_path):
    """``oracle_w128_best_128`` (patience, keep_best) needs ``--heldout N``: exit 2, one line, before anything is
    recorded; an unknown variant or cell is refused the same way."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, str(root / "benchmarks" / "table1.py"), "--out", str(tmp_path / "out"),
                           "--tasks", "pot_food", "--cells", "30", "--variant", "oracle_w128_best_128"],
                          capture_output=True, text=True, cwd=root, timeout=120)
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        "error: the setting 'oracle_w128_best_128' stops on held-out demos (patience, keep_best): give --heldout N"]
    assert not (tmp_path / "out" / "data").exists() and not (tmp_path / "out" / "runs").exists()
    for flag, says in (("--variant", "unknown variant 'nope'"), ("--cells", "unknown cell 'nope'")):
        done = subprocess.run([sys.executable, str(root / "benchmarks" / "table1.py"), "--out", str(tmp_path / "out"),
                               "--tasks", "pot_food", flag, "nope"], capture_output=True, text=True, cwd=root, timeout=120)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"error: {says}"), done.stderr


def test_a_cell_stopped_on_its_held_out_loss_says_so_and_which_weights_it_kept(monkeypatch):
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from _table1_report import budget_line

    held = {"losses": [[500, 0.2], [1000, 0.1], [1500, 0.3]], "lowest_step": 1000, "lowest_loss": 0.1, "patience": 1,
            "kept_step": 1000, "stopped_at": 1500}
    line = budget_line(_summary(extra={"validation": held}))
    assert line.startswith("6000 steps = 12.5 epochs (stopped on its held-out loss, 1 check after its lowest), "
                           "the weights of step 1000 kept (held-out loss 0.1000)")
    assert budget_line(_summary(extra={"validation": {**held, "stopped_at": None, "kept_step": None}})).startswith(
        "6000 steps = 12.5 epochs, 3600 s")  # a logged held-out loss alone changes nothing
    assert budget_line(_summary()).startswith("6000 steps = 12.5 epochs, 3600 s")


def test_the_100_demo_rung_is_its_own_line_and_never_counts_as_l2(tmp_path, monkeypatch):
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from _table1_report import across_settings

    tasks = ["pot_food", "build_bridge", "hang_cup", "cover_object"]
    for task, c, wins, setting in [("pot_food", "30", 6, "img"), ("pot_food", "100", 20, "img"),
                                   ("build_bridge", "100", 17, "img"), ("hang_cup", "100", 30, "oracle"),
                                   ("cover_object", "30", 23, "img")]:
        _cell(task, c, wins, setting=setting).write(tmp_path / setting / f"{task}_{c}.json")
    text = across_settings(tmp_path, "protocol", tasks, lambda t: 1, {"oracle"})
    l2 = next(line for line in text.splitlines() if line.startswith("L2 in any image setting"))
    assert l2.endswith("pot_food 6/32 at best of 1 setting(s), build_bridge not run, hang_cup not run, "
                       "cover_object 23/32 at best of 1 setting(s): not met (1 of 4)")  # the 100-demo cells stay out
    rung = next(line for line in text.splitlines() if line.startswith("L2 at 100 demos"))
    assert "a deviation" in rung and rung.endswith(
        "pot_food 20/32 at best of 1 setting(s), build_bridge 17/32 at best of 1 setting(s), hang_cup not run, "
        "cover_object not run: not met (2 of 4)")  # the exact-pose 30/32 is a diagnostic, not an image cell
    (tmp_path / "img" / "pot_food_100.json").unlink()
    (tmp_path / "img" / "build_bridge_100.json").unlink()
    assert "L2 at 100 demos" not in across_settings(tmp_path, "protocol", tasks, lambda t: 1, {"oracle"})


def test_the_table_gives_each_difference_only_where_both_cells_are_in(monkeypatch):
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from _table1_report import table

    cells = {(t, c): _cell(t, c, w) for t, c, w in [("pot_food", "1", 0), ("pot_food", "1+aug", 16),
                                                   ("hang_cup", "1", 0), ("hang_cup", "1+aug", 8),
                                                   ("hang_cup", "15", 8)]}
    lines = table(cells, ["pot_food", "hang_cup"]).splitlines()
    assert "| 15 workspace demos | not run | 25.0% (8/32; 13-42%) |" in lines
    headline = next(line for line in lines if line.startswith("1 source + R2RDreamer minus 1 source: "))
    assert headline.startswith("1 source + R2RDreamer minus 1 source: pot_food: +50.0 points (95% CI +30.4 to +66.4); ")
    assert "; hang_cup: +25.0 points" in headline
    versus_15 = [line for line in lines if line.startswith("1 source + R2RDreamer minus 15 workspace demos")]
    assert versus_15 == ["1 source + R2RDreamer minus 15 workspace demos: hang_cup: +0.0 points "
                         "(95% CI -20.8 to +20.8)"]  # pot_food has no 15 cell: left out, not read as 0
    del cells["hang_cup", "15"]
    assert "minus 15" not in table(cells, ["pot_food", "hang_cup"])
    assert "wan" not in table(cells, ["pot_food", "hang_cup"])
    cells["pot_food", "1+aug-wan"] = _cell("pot_food", "1+aug-wan", 20)
    lines = table(cells, ["pot_food", "hang_cup"]).splitlines()
    assert "| 1 source + R2RDreamer (wan) | 62.5% (20/32; 45-77%) | not run |" in lines
    assert "1 source + R2RDreamer, learned (wan) minus classical completion: pot_food: +12.5 points " \
           "(95% CI -11.3 to +34.4)" in lines


def test_table1_rebuilds_the_plots_from_the_summaries_into_their_own_folder(tmp_path):
    """--table-only --plots DIR: one success plot per task with a current cell goes to DIR,
    nothing else does, and nothing is recorded or trained under --out."""
    import subprocess
    import sys
    from pathlib import Path

    from r2rdreamer.sim.tasks import make_task

    root = Path(__file__).resolve().parents[2]
    cells = tmp_path / "cells"
    _summary(extra={"task_revision": make_task("pot_food").revision, "setting": "long64"}).write(
        cells / "pot_food_1+aug.json")
    done = subprocess.run([sys.executable, str(root / "benchmarks" / "table1.py"), "--out", str(tmp_path / "out"),
                           "--cells-dir", str(cells), "--plots", str(tmp_path / "plots"), "--table-only"],
                          capture_output=True, text=True, cwd=root, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "| 1 source + R2RDreamer (classical) | 50.0% (1/2;" in done.stdout
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == ["pot_food_success.png"]
    assert (tmp_path / "plots" / "pot_food_success.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "out" / "runs").exists() and not (tmp_path / "out" / "data").exists()


def test_a_run_reports_the_cells_another_run_finished_meanwhile(tmp_path, monkeypatch, capsys):
    """Two table1.py runs sharing one --cells-dir: the table a run prints at its end holds the
    cell the other run wrote while this one trained, not only the summaries it found at its start."""
    import sys
    from pathlib import Path

    from r2rdreamer.sim.tasks import make_task

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import table1

    cells = tmp_path / "cells"

    def current(task: str, cell: str, wins: int) -> CellSummary:
        return _cell(task, cell, wins, setting="long64", task_revision=make_task(task).revision)

    def run_cell(task, cell, out, args):  # this run's training; meanwhile the other run finishes its cell
        current("hang_cup", "15", 8).write(cells / "hang_cup_15.json")
        return current(task, cell, 16)

    monkeypatch.setattr(table1, "run_cell", run_cell)
    monkeypatch.setattr(sys, "argv", ["table1.py", "--out", str(tmp_path / "out"), "--cells-dir", str(cells),
                                      "--tasks", "pot_food", "--cells", "1", "--plots", str(tmp_path / "plots")])
    table1.main()
    lines = capsys.readouterr().out.splitlines()
    assert "| 1 source demo | 50.0% (16/32; 34-66%) | not run | not run | not run |" in lines
    assert "| 15 workspace demos | not run | 25.0% (8/32; 13-42%) | not run | not run |" in lines
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == ["hang_cup_success.png", "pot_food_success.png"]


def test_table1s_shared_policy_config_is_replaced_whole_not_rewritten_in_place(tmp_path, monkeypatch):
    """Two table1.py runs with one --out both write OUT/policy_VARIANT.yaml at their start; the
    file is replaced by a rename, so a run reading it meanwhile holds the whole old text (an in-place
    rewrite would show it an empty file and a wrong batch), and the new one is whole too."""
    import argparse
    from pathlib import Path

    import yaml

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import table1

    out = tmp_path / "out"
    out.mkdir()
    shared = out / "policy_obj_w128_128.yaml"
    shared.write_text("batch: 32\n# the other run's copy\n")
    reading = shared.open()  # the other run, between opening the file and reading it
    args = argparse.Namespace(variant="obj_w128_128", policy_config=None, size=None, steps=None, out=out,
                              cells_dir=None, preset=None, batch=None, heldout=None)
    table1.apply_variant(args)
    assert reading.read() == "batch: 32\n# the other run's copy\n"
    reading.close()
    assert yaml.safe_load(shared.read_text())["batch"] == args.batch == 32
    assert sorted(p.name for p in out.iterdir()) == ["policy_obj_w128_128.yaml"]  # no temporary left


def test_table1s_wan_cell_trains_its_completion_on_the_source_at_the_policys_image_size(source, tmp_path, monkeypatch):
    """Without --wan-checkpoint the 1+aug-wan cell trains small-cpu on pairs of the task's own source
    demo at the policy's image_resize ([height, width]), records both commands, reuses the pairs
    and resumes the run when asked again, and hands augmentation that size as completion.wan.size."""
    import argparse
    import json
    from pathlib import Path

    import yaml

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import table1
    from _completion_cell import completion_checkpoint, model_size, wan_run_config

    policy = tmp_path / "policy.yaml"
    policy.write_text("image_resize: [16, 24]\nbatch: 32\n")
    assert model_size(policy, "160x120") == (24, 16) and model_size(None, "128x96") == (128, 96)
    cropped = tmp_path / "cropped.yaml"
    cropped.write_text("image_crop: [0, 0, 60, 80]\nimage_resize: [16, 24]\n")
    assert model_size(cropped, "160x120") is None and model_size(policy, "160x120", window=0.3) is None
    refused = argparse.Namespace(policy_config=cropped, size="160x120", window=None, wan_checkpoint=None)
    with pytest.raises(InputError, match="image_crop"):
        completion_checkpoint(source, tmp_path, "build_bridge", refused, [], table1.cli, table1.made)
    given = argparse.Namespace(policy_config=cropped, size="160x120", window=None, wan_checkpoint="ckpt")
    _, kept = completion_checkpoint(source, tmp_path, "build_bridge", given, [], table1.cli, table1.made)
    assert kept["size"] is None  # a given checkpoint runs at its own trained size where the policy crops
    args = argparse.Namespace(policy_config=policy, size="160x120", window=None, wan_checkpoint=None, wan_steps=2,
                              wan_pairs=2, seed=0)
    log: list[str] = []
    ckpt, extra = completion_checkpoint(source, tmp_path, "build_bridge", args, log, table1.cli, table1.made)
    meta = json.loads((ckpt / "checkpoint.json").read_text())
    assert meta["step"] == 2 and meta["trained_size"] == [24, 16]
    assert extra["size"] == [24, 16] and extra["steps"] == 2 and extra["trained_here"] and extra["pairs"] == 2
    pairs = tmp_path / "build_bridge_completion24x16" / "pairs2"
    from r2rdreamer.completion.wan.pairs import load_pair, read_index

    assert load_pair(pairs, read_index(pairs)[0])["target"].shape == (17, 16, 24, 3)
    assert [line.split()[:3] for line in log] == [["r2rdreamer", "completion", "pairs"],
                                                   ["r2rdreamer", "completion", "train"]]
    stamp = (pairs / "index.json").stat().st_mtime_ns
    again: list[str] = []
    assert completion_checkpoint(source, tmp_path, "build_bridge", args, again, table1.cli, table1.made)[0] == ckpt
    assert again == log and (pairs / "index.json").stat().st_mtime_ns == stamp  # pairs reused, run already done
    workspace = tmp_path / "ws.yaml"
    workspace.write_text("editing: {sampling: {regions: {}}}\n")
    made = yaml.safe_load(wan_run_config(workspace, [24, 16], tmp_path / "ws_wan.yaml").read_text())
    assert made == {"editing": {"sampling": {"regions": {}}}, "completion": {"wan": {"size": [24, 16]}}}
    unsized = yaml.safe_load(wan_run_config(workspace, None, tmp_path / "ws_wan.yaml").read_text())
    assert unsized == {"editing": {"sampling": {"regions": {}}}}


def test_table1_asks_augment_again_over_an_existing_dataset(tmp_path, monkeypatch):
    """A ``1+aug`` cell whose augmented dataset exists still runs ``augment`` (which reuses its own
    finished run, or refuses one made with another checkpoint, config or seed: tests/augment), so
    a dataset is never reused on its existence alone."""
    import argparse
    from pathlib import Path

    import r2rdreamer.sim.coverage as coverage
    from r2rdreamer.sim.tasks import revision_tag

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import table1

    calls: list[tuple[str, ...]] = []
    monkeypatch.setattr(table1, "cli", lambda log, *args, **kw: calls.append(args) or "")
    monkeypatch.setattr(table1, "recorded", lambda log, path, task, *args: path)
    monkeypatch.setattr(table1, "workspace_run_config", lambda source, task, path: path)
    monkeypatch.setattr(table1, "subset", lambda src, dst, count, extra=(): dst)
    monkeypatch.setattr(coverage, "dataset_placements", lambda path: [])
    monkeypatch.setattr(coverage, "coverage", lambda *args, **kw: 0.0)
    aug = tmp_path / "data" / "64x64" / f"{revision_tag('pot_food')}_1+aug2"
    (aug / "dataset").mkdir(parents=True)
    table1.cell_data("pot_food", "1+aug", tmp_path, argparse.Namespace(size="64x64", seed=0, num=2), [])
    assert len(calls) == 1 and calls[0][0] == "augment" and calls[0][calls[0].index("--out") + 1] == str(aug)

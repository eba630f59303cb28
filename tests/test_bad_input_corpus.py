"""The bad-input corpus: every command against damaged datasets of each format, hostile paths,
impossible sizes and counts, config values of the wrong type and half-made folders. Every case
asserts exit code 2, one line on stderr that says what is wrong, no traceback, and that no file
under the watched folders (the damaged inputs and the case's own folder) was written or changed.

``CASES`` is the corpus: ``(id, expected fragment of the message, argv)``; ``{name}`` in an
argument is a path from the ``inputs`` fixture, ``{out}`` a path in the case's folder that does
not exist."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from _helpers import refused


def _truncate(path: Path, fraction: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])


def _edit_json(path: Path, edit) -> None:
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


# name -> (source format, damage applied to a copy)
DAMAGES = {
    "lr_parquet": ("lerobot", lambda p: _truncate(next((p / "data").rglob("*.parquet")))),
    "lr_info": ("lerobot", lambda p: _truncate(p / "meta" / "info.json")),
    "lr_fps": ("lerobot", lambda p: _edit_json(p / "meta" / "info.json", lambda d: d.update(fps="ten"))),
    "lr_features": ("lerobot", lambda p: _edit_json(p / "meta" / "info.json", lambda d: d.update(features=[]))),
    "lr_episodes": ("lerobot", lambda p: _truncate(next((p / "meta" / "episodes").rglob("*.parquet")))),
    "lr_mp4": ("lerobot", lambda p: _truncate(next((p / "videos" / "observation.images.front").rglob("*.mp4")), 0.3)),
    "lr_stats": ("lerobot", lambda p: (p / "meta" / "stats.json").unlink()),
    "h5_trunc": ("hdf5", lambda p: _truncate(p, 0.3)),
    "f_json": ("folder", lambda p: next(p.glob("*/episode.json")).write_text("{not json")),
    "f_list": ("folder", lambda p: next(p.glob("*/episode.json")).write_text("[1, 2]")),
    "f_fps": ("folder", lambda p: _edit_json(next(p.glob("*/episode.json")), lambda d: d.update(fps="ten"))),
    "f_png": ("folder", lambda p: sorted(p.glob("*/rgb/front/*.png"))[3].write_bytes(b"not a png")),
}
# what the message says for each damage, whichever command reads it
SAYS = {
    "lr_parquet": "data/chunk-000/file-000.parquet: cannot load LeRobot dataset",
    "lr_info": "meta/info.json: cannot parse",
    "lr_fps": "meta/info.json: fps: must be a number, got 'ten'",
    "lr_features": "meta/info.json: features: must be an object",
    "lr_episodes": "meta/episodes/chunk-000/file-000.parquet: cannot load LeRobot dataset",
    "lr_mp4": "videos/observation.images.front/chunk-000/file-000.mp4: cannot decode frames",
    "h5_trunc": "cannot open HDF5 (truncated or corrupt?)",
    "f_json": "episode.json: cannot parse",
    "f_list": "episode.json: must contain a mapping at top level",
    "f_fps": "episode.json: fps: must be a positive number, got 'ten'",
    "f_png": "cannot decode image",
}
NOT_LEROBOT = "policy training reads LeRobot datasets"

# every command that reads a dataset, as it is called on one (``{src}``)
READERS = {
    "inspect": ["inspect", "{src}"],
    "convert": ["convert", "{src}", "{out}"],
    "augment": ["augment", "{src}", "--out", "{out}", "--num", "1", "--quiet"],
    "plan": ["plan", "{src}", "--num", "1"],
    "calibrate": ["calibrate", "{src}", "--out", "{out}.yaml"],
    "segment": ["segment", "{src}", "--out", "{out}", "--backend", "given"],
    "depth": ["depth", "{src}", "--out", "{out}", "--fill-holes"],
    "sim-replay": ["sim", "replay", "{src}", "--out", "{out}.json"],
    "policy-train": ["policy", "train", "{src}", "--out", "{out}", "--steps", "1"],
}

CASES: list[tuple[str, str, list[str]]] = []
for damage in ("lr_info", "h5_trunc", "f_fps"):  # each command against each format
    for command, argv in READERS.items():
        says = NOT_LEROBOT if command == "policy-train" and not damage.startswith("lr_") else SAYS[damage]
        CASES.append((f"{command}-{damage}", says, [a.replace("{src}", "{" + damage + "}") for a in argv]))
for damage, says in SAYS.items():  # every damage through the reader every command shares
    if damage not in ("lr_info", "h5_trunc", "f_fps"):
        CASES.append((f"inspect-{damage}", says, ["inspect", "{" + damage + "}"]))
CASES += [
    ("policy-train-no-stats", "meta/stats.json is missing", ["policy", "train", "{lr_stats}", "--out", "{out}"]),
    ("policy-train-parquet", SAYS["lr_parquet"], ["policy", "train", "{lr_parquet}", "--out", "{out}"]),
    # impossible sizes and counts
    ("augment-size-huge", "beyond any camera", ["augment", "{source}", "--out", "{out}", "--size", "100000x100000"]),
    ("augment-num-huge", "GB free", ["augment", "{source}", "--out", "{out}", "--num", "1000000000", "--quiet"]),
    ("augment-num-zero", "--num: must be at least 1", ["augment", "{source}", "--out", "{out}", "--num", "0"]),
    ("augment-workers-huge", "--workers: must be in 1..", ["augment", "{source}", "--out", "{out}", "--workers",
                                                           "100000"]),
    ("augment-episode-out-of-range", "episode 9 out of range", ["augment", "{source}", "--out", "{out}",
                                                                "--episodes", "9"]),
    ("augment-size-text", "expected WIDTHxHEIGHT", ["augment", "{source}", "--out", "{out}", "--size", "big"]),
    ("sim-record-episodes-huge", "--episodes / --size", ["sim", "record", "--task", "pot_food", "--out", "{out}",
                                                         "--episodes", "1000000000"]),
    ("sim-record-size-huge", "beyond any camera", ["sim", "record", "--task", "pot_food", "--out", "{out}",
                                                   "--size", "100000x100000"]),
    ("demo-num-huge", "GB free", ["demo", "--out", "{out}", "--num", "1000000000"]),
    ("demo-size-huge", "beyond any camera", ["demo", "--out", "{out}", "--size", "9000x9000"]),
    ("demo-num-zero", "--num: must be at least 1", ["demo", "--out", "{out}", "--num", "0"]),
    ("policy-train-steps-zero", "steps must be >= 1", ["policy", "train", "{lerobot}", "--out", "{out}", "--steps",
                                                        "0"]),
    ("policy-train-minutes-negative", "minutes must be > 0", ["policy", "train", "{lerobot}", "--out", "{out}",
                                                              "--minutes", "-1"]),
    ("policy-eval-trials-zero", "--trials: must be in 1..32", ["policy", "eval", "{policy_run}", "--trials", "0"]),
    ("depth-max-hole-zero", "--max-hole: must be at least 1 px", ["depth", "{folder}", "--out", "{out}",
                                                                  "--fill-holes", "--max-hole", "0"]),
    ("calibrate-frames-one", "--frames: must be at least 2", ["calibrate", "{folder}", "--out", "{out}.yaml",
                                                              "--frames", "1"]),
    ("pairs-num-zero", "--num: must be at least 1", ["completion", "pairs", "{folder}", "--out", "{out}", "--num",
                                                     "0"]),
    # config values of the wrong type, and config files that are not configs
    ("augment-config-unknown-key", "unknown key 'num_objects'", ["augment", "{source}", "--out", "{out}",
                                                                 "--config", "{cfg_unknown}"]),
    ("augment-config-type", "output.crf: must be a number (integer), got 'high'", [
        "augment", "{source}", "--out", "{out}", "--config", "{cfg_type}"]),
    ("augment-config-wan-size", "completion.wan: size must be [width, height], both positive", [
        "augment", "{source}", "--out", "{out}", "--config", "{cfg_wan_size}"]),
    ("augment-config-list", "must contain a mapping at top level", ["augment", "{source}", "--out", "{out}",
                                                                    "--config", "{cfg_list}"]),
    ("plan-config-syntax", "cannot parse", ["plan", "{source}", "--config", "{cfg_syntax}"]),
    ("policy-config-type", "steps: must be a number (integer), got 'lots'", [
        "policy", "train", "{lerobot}", "--out", "{out}", "--config", "{policy_cfg_type}"]),
    ("policy-override-type", "overrides.n_obs_steps: must be a number (integer), got 'lots'", [
        "policy", "train", "{lerobot}", "--out", "{out}", "--config", "{policy_cfg_override}"]),
    ("policy-override-unknown", "overrides.no_such_field: not a setting of DiffusionConfig", [
        "policy", "train", "{lerobot}", "--out", "{out}", "--config", "{policy_cfg_unknown}"]),
    ("completion-config-type", "steps: must be a number (integer), got 'lots'", [
        "completion", "train", "--config", "{policy_cfg_type}", "--out", "{out}"]),
    ("calibration-is-a-folder", "is a directory, not a YAML or JSON file", ["inspect", "{folder}", "--calibration",
                                                                             "{half_run}"]),
    ("calibration-type", "cameras.front.K: is not a numeric array", ["inspect", "{folder}", "--calibration",
                                                                     "{calib_type}"]),
    # hostile paths
    ("missing-dataset", "no such file or directory", ["inspect", "{out}"]),
    ("newline-in-path", "no such file or directory", ["inspect", "{out}\nsecond line"]),
    ("empty-folder", "neither a LeRobot dataset", ["inspect", "{empty}"]),
    ("convert-into-source", "dst: is inside the source dataset", ["convert", "{folder}", "{folder}/copy"]),
    ("convert-onto-source", "dst: is inside the source dataset", ["convert", "{folder}", "{folder}", "--overwrite"]),
    ("convert-around-source", "dst: contains the source dataset", ["convert", "{folder}", "{datasets}",
                                                                   "--overwrite"]),
    ("depth-into-source", "--out: is inside the source dataset", ["depth", "{folder}", "--out", "{folder}/d",
                                                                  "--fill-holes"]),
    ("segment-into-source", "--out: is inside the source dataset", ["segment", "{folder}", "--out", "{folder}/s",
                                                                    "--backend", "given"]),
    ("calibrate-into-source", "--out: is inside the source dataset", ["calibrate", "{folder}", "--out",
                                                                      "{folder}/c.yaml"]),
    ("plan-onto-source", "--out: is inside the source dataset", ["plan", "{hdf5}", "--out", "{hdf5}",
                                                                 "--overwrite"]),
    ("augment-out-under-file", "cannot be created", ["augment", "{source}", "--out", "{a_file}/run"]),
    ("augment-out-in-proc", "cannot be created", ["augment", "{source}", "--out", "/proc/r2rdreamer/run"]),
    # half-made folders
    ("policy-eval-empty-policy", "a half-made policy run", ["policy", "eval", "{half_policy}"]),
    ("policy-eval-not-a-run", "not a policy run", ["policy", "eval", "{folder}"]),
    ("policy-pretrained-empty", "not a lerobot policy checkpoint", ["policy", "train", "{lerobot}", "--out", "{out}",
                                                                     "--pretrained", "{empty}"]),
    ("report-no-report", "is not an augment run", ["report", "{empty}"]),
    ("report-damaged-json", "augment_report.json: is not valid JSON", ["report", "{damaged_run}"]),
    ("report-empty-json", "augment_report.json: requested: missing", ["report", "{half_run}"]),
    ("view-damaged-json", "augment_report.json: is not valid JSON", ["view", "{damaged_run}", "--episode", "0"]),
    ("score-no-dataset", "is not an augment run directory", ["score", "{empty}", "--truth", "{folder}", "--out",
                                                             "{out}.json"]),
    ("score-no-control", "has no control/ dataset", ["score", "{half_run}", "--truth", "{folder}", "--out",
                                                     "{out}.json"]),
    ("completion-no-index", "not a pair folder", ["completion", "train", "--pairs", "{empty}", "--out", "{out}"]),
    ("completion-damaged-index", "index.json: cannot parse", ["completion", "train", "--pairs", "{pairs_damaged}",
                                                              "--out", "{out}"]),
    ("completion-missing-pair", "pairs[0].file: pairs/p0.npz is missing", [
        "completion", "train", "--pairs", "{pairs_missing}", "--out", "{out}"]),
    ("augment-half-checkpoint", "not a completion checkpoint", ["augment", "{source}", "--out", "{out}",
                                                                "--completion", "wan", "--completion-checkpoint",
                                                                "{half_checkpoint}"]),
    ("augment-checkpoint-size", "checkpoint.json: trained_size must be [width, height] in positive pixels", [
        "augment", "{source}", "--out", "{out}", "--completion", "wan", "--completion-checkpoint",
        "{sized_checkpoint}"]),
    ("depth-empty-model", "not a depth-estimation model folder", ["depth", "{folder}", "--out", "{out}",
                                                                  "--estimate", "{empty}"]),
]


@pytest.fixture(scope="session")
def inputs(written, source, tmp_path_factory) -> dict[str, Path]:
    """The corpus' inputs, made once: damaged copies of each format, configs of the wrong type,
    half-made folders (read-only: every case checks it left them as they were)."""
    root = tmp_path_factory.mktemp("corpus")
    paths: dict[str, Path] = {"inputs": root, "source": source, "datasets": written["folder"].parent, **written}
    for name, (fmt, damage) in DAMAGES.items():
        dst = root / (f"{name}.hdf5" if fmt == "hdf5" else name)
        (shutil.copytree if written[fmt].is_dir() else shutil.copy)(written[fmt], dst)
        damage(dst)
        paths[name] = dst
    files = {"cfg_unknown": "num_objects: 3\n", "cfg_type": "output: {crf: high}\n",
             "cfg_wan_size": "completion: {wan: {size: [64, 0]}}\n", "cfg_list": "- 1\n- 2\n",
             "cfg_syntax": "a: [1, 2\n", "policy_cfg_type": "steps: lots\n",
             "policy_cfg_override": "overrides: {n_obs_steps: lots}\n",
             "policy_cfg_unknown": "overrides: {no_such_field: 1}\n",
             "calib_type": "cameras:\n  front:\n    K: [[a, b, c], [d, e, f], [g, h, i]]\n", "a_file": "x"}
    for name, text in files.items():
        paths[name] = root / f"{name}.yaml"
        paths[name].write_text(text)
    for name in ("empty", "half_run", "damaged_run", "half_policy", "pairs_damaged", "pairs_missing",
                 "half_checkpoint", "sized_checkpoint", "policy_run"):
        paths[name] = root / name
        paths[name].mkdir()
    (paths["half_run"] / "dataset").mkdir()
    (paths["half_run"] / "augment_report.json").write_text("{}")
    (paths["damaged_run"] / "augment_report.json").write_text('{"requested": 2, "produ')
    (paths["half_policy"] / "policy").mkdir()
    (paths["half_policy"] / "run.json").write_text("{}")
    (paths["pairs_damaged"] / "index.json").write_text("{oops")
    (paths["pairs_missing"] / "index.json").write_text('{"pairs": [{"file": "pairs/p0.npz"}]}')
    (paths["half_checkpoint"] / "checkpoint.json").write_text("{}")
    (paths["sized_checkpoint"] / "checkpoint.json").write_text('{"preset": "small-cpu", "trained_size": [64, 0]}')
    (paths["sized_checkpoint"] / "weights.safetensors").write_text("")
    (paths["policy_run"] / "run.json").write_text("{}")
    (paths["policy_run"] / "policy").mkdir()
    for name in ("config.json", "model.safetensors"):
        (paths["policy_run"] / "policy" / name).write_text("{}")
    return paths


def test_the_corpus_covers_every_command():
    """Each command has cases, and each format is read damaged by each dataset-reading command."""
    argvs = [argv for _, _, argv in CASES]
    for command in ("inspect", "convert", "augment", "plan", "segment", "depth", "score", "calibrate", "report",
                    "view", "demo"):
        assert any(a[0] == command for a in argvs), command
    for pair in (("sim", "replay"), ("sim", "record"), ("policy", "train"), ("policy", "eval"),
                 ("completion", "train"), ("completion", "pairs")):
        assert any(tuple(a[:2]) == pair for a in argvs), pair
    assert len({case for case, _, _ in CASES}) == len(CASES)


@pytest.mark.parametrize("says, argv", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_refused_with_one_line_and_nothing_written(inputs, tmp_path, capfd, says, argv):
    names = {**{k: str(v) for k, v in inputs.items()}, "out": str(tmp_path / "out")}
    args = [a.format(**names) for a in argv]
    refused(capfd, says, *args, watch=(inputs["inputs"], inputs["datasets"], tmp_path))

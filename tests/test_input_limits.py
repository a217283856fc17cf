"""Inputs that would exhaust memory are refused, messages quote at most a short prefix of a value, and
result records that lie are refused naming the file (docs/RELIABILITY.md)."""

from __future__ import annotations

import json
import resource
import shutil
from pathlib import Path

import pytest

from bimapper.cli import main
from bimapper.config import load_config
from bimapper.config.io import MAX_YAML_VALUES
from bimapper.errors import ConfigError
from bimapper.experiments.records import RecordError, read_record, seal
from bimapper.files import MAX_INPUT_BYTES


def _bomb() -> str:
    """About 520 bytes: nine levels of nine aliases, 9^10 (3.5 billion) strings once expanded."""
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for k in range(1, 9):
        lines.append(f"a{k}: &a{k} [" + ",".join([f"*a{k - 1}"] * 9) + "]")
    lines.append("data:\n  classes: [" + ",".join(["*a8"] * 9) + "]")
    return "\n".join(lines) + "\n"


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_a_nested_alias_bomb_is_refused_at_once(tmp_path, capsys):
    path = tmp_path / "bomb.yaml"
    path.write_text(_bomb())
    assert path.stat().st_size < 600
    before = _peak_rss_mib()
    assert main(["config", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: expands to more than {MAX_YAML_VALUES} values (nested aliases?)" in err
    assert len(err) < 400 and _peak_rss_mib() - before < 200


def test_recursive_aliases_are_refused_and_small_anchors_still_work(tmp_path):
    loop = tmp_path / "loop.yaml"
    loop.write_text("train:\n  milestones: &m [1, *m]\n")
    with pytest.raises(ConfigError, match="alias refers to itself"):
        load_config(loop)
    fine = tmp_path / "fine.yaml"
    fine.write_text("train:\n  milestones: &m [3, 6]\nmodel:\n  aml:\n    start_epoch: 2\nseed: 7\n")
    assert load_config(fine).train.milestones == (3, 6)


def test_a_huge_config_file_is_refused_before_parsing(tmp_path, monkeypatch):
    path = tmp_path / "huge.yaml"
    path.write_text("train:\n  milestones: [" + "1," * (MAX_INPUT_BYTES // 2) + "1]\n")

    def never(*args, **kwargs):
        raise AssertionError("parsed a file over the size limit")

    monkeypatch.setattr("bimapper.config.io._load_yaml", never)
    with pytest.raises(ConfigError, match=rf"config file {path} is \d+ bytes; at most {MAX_INPUT_BYTES} are read"):
        load_config(path)


def test_type_errors_quote_a_short_prefix_of_the_value(tmp_path):
    path = tmp_path / "long.yaml"
    path.write_text("data:\n  classes: [" + ", ".join(f"name{i}" for i in range(40_000)) + "]\n")  # 0.4 MB
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value).startswith("data.classes: expected str, got ['name0'") and len(str(info.value)) < 300
    with pytest.raises(ConfigError, match=r"characters, at most 10000"):
        load_config(None, ["train.milestones=[" + "1," * 20_000 + "1]"])


# ---- result records -------------------------------------------------------------------------------

SHIPPED = sorted(Path(__file__).resolve().parents[1].joinpath("results").glob("table3/*/seed0.json"))


@pytest.fixture
def results(tmp_path):
    """Two experiments' records (copies of committed ones) and an experiment file for the first."""
    root = tmp_path / "results"
    for src in SHIPPED[:2]:
        dst = root / "exp" / src.parent.name / "seed0.json"
        dst.parent.mkdir(parents=True)
        shutil.copy(src, dst)
    other = root / "other" / "v" / "seed0.json"
    other.parent.mkdir(parents=True)
    shutil.copy(SHIPPED[0], other)
    return root


def test_committed_records_read_and_new_ones_are_sealed(results):
    path = results / "exp" / SHIPPED[0].parent.name / "seed0.json"
    record = read_record(path)
    assert "metrics_sha256" not in record  # older records: checked for consistency
    sealed = seal(record)
    path.write_text(json.dumps(sealed))
    assert read_record(path)["metrics_sha256"] == sealed["metrics_sha256"]
    sealed["metrics"]["cd"][0] += 0.5  # any metric edited: the checksum says so
    path.write_text(json.dumps(sealed))
    with pytest.raises(RecordError, match=rf"{path}: its metrics do not match their checksum"):
        read_record(path)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda text: text[: len(text) // 2], r"is not valid JSON \(truncated or edited\?"),
        (lambda text: "", r"is empty"),
        (lambda text: "[1, 2]", r"expected a JSON object at the top level, got list"),
        (
            lambda text: json.dumps({**json.loads(text), "metrics": {**json.loads(text)["metrics"], "miou": 0.99}}),
            r"metrics\.miou is 0\.990000 but the mean of its class IoUs \(metrics\.iou\) is 0\.\d+",
        ),
        (lambda text: json.dumps({k: v for k, v in json.loads(text).items() if k != "config_hash"}), r"no config_hash"),
    ],
    ids=["truncated", "empty", "not-an-object", "edited-miou", "no-hash"],
)
def test_a_bad_record_is_an_error_naming_it(results, edit, message):
    path = results / "exp" / SHIPPED[0].parent.name / "seed0.json"
    path.write_text(edit(path.read_text()))
    with pytest.raises(RecordError, match=rf"result record {path}:? {message}"):
        read_record(path)


def test_status_names_a_bad_record_and_it_does_not_block_other_experiments(results, tmp_path, capsys):
    from bimapper.experiments.runner import shareable_record

    good = read_record(results / "other" / "v" / "seed0.json")
    bad = results / "exp" / SHIPPED[0].parent.name / "seed0.json"
    bad.write_text(bad.read_text()[:100])
    with pytest.warns(UserWarning, match=rf"skipped: result record {bad} is not valid JSON"):
        found = shareable_record(results, good["config_hash"], 0, None)
    assert found is not None and found[0] == results / "other" / "v" / "seed0.json"
    exp = tmp_path / "exp.yaml"
    exp.write_text(f"base: synthetic-demo\nseeds: [0]\nvariants:\n  - name: {SHIPPED[0].parent.name}\n")
    for command in ("status", "report"):
        assert main(["experiment", command, str(exp), "--results", str(results)]) == 2
        err = capsys.readouterr().err
        assert f"result record {bad} is not valid JSON" in err and "Traceback" not in err

"""The experiment runner: records per (variant, seed), skipped when done, resumed when cut short,
refused when the definition changed; the report with mean +- std, n and the paper's column."""

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from bimapper.cli import main
from bimapper.config import config_from_dict
from bimapper.engine.run_folder import RunFolderError
from bimapper.errors import ConfigError
from bimapper.experiments import load_experiment, report_experiment, run_experiment
from bimapper.experiments.runner import _git_commit, run_lock
from bimapper.experiments.spec import config_hash
from bimapper.machine import cpu_model, host_fingerprint

TINY = """base: tiny-cpu.yaml
data:
  synthetic: {scenes: {train: 2, val: 1, test: 1}, frames: 2, towns: {train: 1, val: 1, test: 1}}
gt: {line_width: 2}
train: {epochs: 2, samples_per_epoch: 2, batch_size: 2, num_workers: 0, val_samples: 2}
model: {aml: {start_epoch: 1}}
"""

EXPERIMENT = """name: tiny-table
base: tiny.yaml
seeds: [0, 1]
variants:
  - name: bimapper
    paper: {miou: 40.0}
  - name: gv
    config: [models/gv_only]
"""


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    root = tmp_path_factory.mktemp("experiment")
    (root / "tiny.yaml").write_text(TINY)
    (root / "tiny-table.yaml").write_text(EXPERIMENT)
    exp = load_experiment(root / "tiny-table.yaml")
    lines = []
    records = run_experiment(exp, root / "results", root / "runs", workers=1, echo=lines.append)
    return root, exp, records, lines


@pytest.mark.slow
def test_every_variant_and_seed_leaves_a_record(ran):
    root, exp, records, lines = ran
    assert [(r["variant"], r["seed"]) for r in records] == [("bimapper", 0), ("bimapper", 1), ("gv", 0), ("gv", 1)]
    record = json.loads((root / "results" / "tiny-table" / "gv" / "seed1.json").read_text())
    assert record["metrics"]["model"] == "gv_only" and record["metrics"]["split"] == "val"
    assert len(record["config_hash"]) == 16 and record["wall_time_s"] > 0 and record["bimapper"]
    assert record["machine"]["cpu"] == cpu_model() and record["machine"]["threads"] >= 1 and record["machine"]["torch"]
    assert record["machine"]["host"] == host_fingerprint() and record["machine"]["numpy"] == np.__version__
    # the resolved config that ran: loading it gives the recorded hash back
    assert config_hash(config_from_dict(yaml.safe_load(record["config"]))) == record["config_hash"]
    assert record["command"] == f"bimapper experiment run {root / 'tiny-table.yaml'} --only gv --seeds 1"
    assert lines[0].startswith("[1/4] tiny-table/bimapper seed 0: running (config ")
    assert "about" in lines[-2] and "min left" in lines[-2]  # the last run's ETA from the finished ones
    assert records[0]["config_hash"] == records[1]["config_hash"] != records[2]["config_hash"]  # seed not in it


@pytest.mark.slow
def test_a_second_run_skips_and_a_changed_variant_is_refused(ran, tmp_path):
    root, exp, records, _ = ran
    lines = []
    again = run_experiment(exp, root / "results", root / "runs", echo=lines.append)
    assert again == records and all(line.endswith("skipped") for line in lines)
    changed = tmp_path / "tiny-table.yaml"
    shutil.copy(root / "tiny.yaml", tmp_path / "tiny.yaml")
    changed.write_text(
        EXPERIMENT.replace("config: [models/gv_only]", "config: [models/gv_only]\n    set: [model.channels=16]")
    )
    record = root / "results" / "tiny-table" / "gv" / "seed0.json"
    with pytest.raises(ConfigError, match=rf"{record}: recorded with config \w+, but the variant now gives \w+"):
        run_experiment(load_experiment(changed), root / "results", root / "runs", echo=lambda _: None)


@pytest.mark.slow
def test_a_run_cut_short_resumes_from_its_checkpoint_to_the_same_result(ran):
    root, exp, records, _ = ran
    run_dir = root / "runs" / f"{records[1]['config_hash']}-seed1"
    shutil.copy(run_dir / "checkpoints" / "epoch000.ckpt", run_dir / "checkpoints" / "last.ckpt")  # killed in epoch 1
    (root / "results" / "tiny-table" / "bimapper" / "seed1.json").unlink()
    lines = []
    redo = run_experiment(
        exp, root / "results", root / "runs", only=("bimapper",), seeds=(1,), workers=1, echo=lines.append
    )
    assert any("resuming after epoch 1 of 2" in line for line in lines)
    assert redo[0]["metrics"]["miou"] == records[1]["metrics"]["miou"]  # exact resume: the same model


@pytest.mark.slow
def test_a_run_in_use_by_a_live_process_is_refused_and_a_dead_holders_lock_is_taken_over(ran, tmp_path):
    root, exp, records, _ = ran
    run_dir = root / "runs" / f"{records[2]['config_hash']}-seed0"
    record = root / "results" / "tiny-table" / "gv" / "seed0.json"
    saved = record.read_text()
    record.unlink()
    lock = run_dir.with_name(run_dir.name + ".lock")
    host = socket.gethostname()
    lock.write_text(json.dumps({"pid": os.getpid(), "host": host, "started": "2026-12-17 09:00:00"}))
    before = sorted(p.name for p in (run_dir / "checkpoints").iterdir())
    try:
        held = rf"{run_dir}: in use by process {os.getpid()} on {host} since 2026-12-17"
        with pytest.raises(RunFolderError, match=held):
            run_experiment(exp, root / "results", root / "runs", only=("gv",), seeds=(0,), echo=lambda _: None)
        assert not record.exists() and sorted(p.name for p in (run_dir / "checkpoints").iterdir()) == before
        dead = subprocess.Popen([sys.executable, "-c", "pass"])
        dead.wait()
        lock.write_text(json.dumps({"pid": dead.pid, "host": host, "started": "2026-12-17 09:00:00"}))
        with run_lock(run_dir):  # the dead holder's lock is taken over and ours removed afterwards
            assert json.loads(lock.read_text())["pid"] == os.getpid()
            with pytest.raises(RunFolderError, match="in use by process"):
                with run_lock(run_dir):
                    pass
        assert not lock.exists()
    finally:
        lock.unlink(missing_ok=True)
        record.write_text(saved)


def test_a_record_calls_the_code_dirty_for_source_edits_not_for_records_or_docs(tmp_path):
    def git(*args: str) -> None:
        subprocess.run(
            ["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=tmp_path, check=True, capture_output=True
        )

    for name in ("src/model.py", "results/t/v/seed0.json", "docs/RESULTS.md"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("0\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-qm", "start")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()
    (tmp_path / "results/t/v/seed0.json").unlink()  # a record moved aside while the next run trains
    (tmp_path / "docs/RESULTS.md").write_text("1\n")
    assert _git_commit(tmp_path / "src") == (head, False)
    (tmp_path / "src/model.py").write_text("1\n")
    assert _git_commit(tmp_path / "src") == (head, True)
    assert _git_commit(tmp_path / "absent") == (None, None)


@pytest.mark.slow
def test_the_same_configuration_in_another_experiment_is_shared_not_trained_again(ran, tmp_path):
    root, exp, records, _ = ran
    other = root / "other.yaml"
    other.write_text("base: tiny.yaml\nseeds: [0]\nvariants:\n  - {name: full, set: [model.fusion.lv_weight=0.1]}\n")
    lines = []
    shared = run_experiment(load_experiment(other), root / "results", root / "runs", echo=lines.append)
    assert lines == [
        f"[1/1] other/full seed 0: the same run as {root / 'results/tiny-table/bimapper/seed0.json'}, shared"
    ]
    assert shared[0]["metrics"] == records[0]["metrics"] and shared[0]["variant"] == "full"
    assert (root / "results" / "other" / "full" / "seed0.json").is_file()


@pytest.mark.slow
def test_a_variant_starts_from_another_variants_finished_run_of_its_seed(ran):
    root, exp, records, _ = ran
    warm = root / "warm.yaml"
    warm.write_text(
        "base: tiny.yaml\nseeds: [0]\nvariants:\n  - {name: gv, config: [models/gv_only]}\n"
        "  - {name: gv-tuned, config: [models/gv_only], set: [train.init_from=variant:gv, 'train.freeze=[gv]']}\n"
    )
    w = load_experiment(warm)
    cfg = w.config(w.variant("gv-tuned"), 0)
    start = config_hash(w.config(w.variant("gv"), 0))
    assert start == records[2]["config_hash"] and cfg.train.init_from == f"variant:gv@{start}"
    lines = []
    tuned = run_experiment(w, root / "results", root / "runs", workers=1, echo=lines.append)
    assert "shared" in lines[0] and "running" in lines[1]  # gv: tiny-table's run; gv-tuned trains from it
    from bimapper.engine.module import read_checkpoint

    first = read_checkpoint(root / "runs" / f"{start}-seed0" / "checkpoints" / "last.ckpt")["state_dict"]
    last = read_checkpoint(root / "runs" / f"{tuned[1]['config_hash']}-seed0" / "checkpoints" / "last.ckpt")
    assert all(torch.equal(v, last["state_dict"][k]) for k, v in first.items() if k.startswith("model.gv."))
    wanted = r"needs variant gv's finished run of seed 7 .*missing.*--only gv --seeds 7.*--results EMPTY_DIR --runs "
    with pytest.raises(ConfigError, match=wanted):
        run_experiment(w, root / "results", root / "runs", seeds=(7,), only=("gv-tuned",), echo=lambda _: None)
    loop = root / "loop.yaml"
    loop.write_text("base: tiny.yaml\nvariants:\n  - {name: a, set: [train.init_from=variant:a]}\n")
    with pytest.raises(ConfigError, match="must name another variant"):
        load_experiment(loop)


@pytest.mark.slow
def test_a_robustness_plan_scores_the_finished_run_folder_and_reports_each_rigs_drop(ran, monkeypatch):
    import bimapper.experiments.runner as runner

    root, exp, records, _ = ran
    shift = root / "shift.yaml"
    shift.write_text(
        "base: tiny.yaml\nseeds: [0]\nvariants: [{name: bimapper}]\nrobustness: {suites: [rigs], limit: 1}\n"
    )
    monkeypatch.setattr(runner, "train", lambda *a, **k: pytest.fail("a finished run folder must not be trained again"))
    lines = []
    exp_shift = load_experiment(shift)
    [record] = run_experiment(exp_shift, root / "results", root / "runs", echo=lines.append)
    assert "running" in lines[0]  # tiny-table's record has no robustness rows: not shared
    assert record["metrics"] == records[0]["metrics"] and record["config_hash"] == records[0]["config_hash"]
    rob = record["robustness"]
    assert rob["suites"] == ["rigs"] and rob["limit"] == 1 and rob["samples"] == 1
    assert len(rob["rigs"]) == 10 and rob["rigs"][-1]["rig"] == "robot-4cam"
    for row in rob["rigs"]:
        assert row["drop"] == pytest.approx(row["miou"] - rob["nominal"]["miou"])
    assert rob["mean_rig_drop"] == pytest.approx(sum(r["drop"] for r in rob["rigs"]) / 10)
    assert (root / "runs" / f"{record['config_hash']}-seed0" / "robustness" / "robustness.md").is_file()
    text = report_experiment(exp_shift, root / "results")[0].read_text()
    row = next(line for line in text.splitlines() if line.startswith("| bimapper | 1 | ") and "taller" not in line)
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert "| variant | n | nominal mIoU | mean rig drop | taller+0.4m |" in text
    assert cells[2] == f"{100 * rob['nominal']['miou']:.1f}" and cells[3] == f"{100 * rob['mean_rig_drop']:.1f}"
    # a second run skips; tiny-table's bimapper elsewhere stays as it was
    run_experiment(exp_shift, root / "results", root / "runs", echo=lines.append)
    assert lines[-1].endswith("skipped")


@pytest.mark.slow
def test_a_record_without_a_required_metric_is_not_copied_and_its_run_folder_is_scored_again(ran, monkeypatch):
    import bimapper.experiments.runner as runner

    root, exp, records, _ = ran
    spec = "base: tiny.yaml\nseeds: [0]\nvariants: [{{name: {name}}}]\nrequire: [{key}]\n"
    (root / "has.yaml").write_text(spec.format(name="bimapper", key="vector.hdmapnet"))
    (root / "lacks.yaml").write_text(spec.format(name="bimapper", key="vector.a_later_metric"))
    lines = []
    run_experiment(load_experiment(root / "has.yaml"), root / "results", root / "runs", echo=lines.append)
    assert lines[-1].endswith("shared")  # today's records carry HDMapNet's AP
    monkeypatch.setattr(runner, "train", lambda *a, **k: pytest.fail("a finished run folder must not be trained again"))
    [record] = run_experiment(load_experiment(root / "lacks.yaml"), root / "results", root / "runs", echo=lines.append)
    assert "running" in lines[-2] and "shared_from" not in record
    assert record["metrics"]["miou"] == records[0]["metrics"]["miou"]
    (root / "bad.yaml").write_text(spec.format(name="bimapper", key="[1]"))
    with pytest.raises(ConfigError, match=r"bad.yaml.require: expected a string or a list of strings"):
        load_experiment(root / "bad.yaml")


@pytest.mark.slow
def test_status_lists_recorded_copyable_stale_and_left_runs_and_counts_distinct_trainings(ran, tmp_path, capsys):
    root, exp, records, _ = ran
    (tmp_path / "tiny.yaml").write_text(TINY)
    plan = tmp_path / "plan.yaml"  # same as tiny-table's bimapper / a new config / a robustness plan on bimapper
    plan.write_text(
        "base: tiny.yaml\nseeds: [0, 1]\nvariants:\n  - {name: same, set: [model.fusion.lv_weight=0.1]}\n"
        "  - {name: new, set: [model.channels=8]}\n"
    )
    shift = tmp_path / "rigs.yaml"
    shift.write_text("base: tiny.yaml\nseeds: [0]\nvariants: [{name: b}]\nrobustness: {suites: [rigs], limit: 3}\n")
    stale = tmp_path / "tiny-table.yaml"  # tiny-table with its gv row changed
    stale.write_text(
        EXPERIMENT.replace("config: [models/gv_only]", "config: [models/gv_only]\n    set: [model.channels=8]")
    )
    files = [str(stale), str(plan), str(shift)]
    assert main(["experiment", "status", *files, "--results", str(root / "results")]) == 0
    out = capsys.readouterr().out.splitlines()
    state = {line.split(":")[0]: line.split(": ", 1)[1].split(" (config")[0] for line in out[:-1]}
    assert state["tiny-table/bimapper seed 1"] == "recorded" and state["tiny-table/gv seed 0"] == "stale"
    source = state["plan/same seed 0"].removeprefix("shared from ")  # tiny-table's record or another test's copy
    assert json.loads(Path(source).read_text())["config_hash"] == records[0]["config_hash"]
    assert state["plan/new seed 1"] == "to run"
    assert state["rigs/b seed 0"] == "to run"  # the copyable record has no robustness rows
    # the changed gv row and plan/new are two configs (2 seeds each); rigs/b is tiny-table's bimapper config
    hashes = {
        line.split("(config ")[1].rstrip(")") for line in out[:-1] if "tiny-table/gv" in line or "plan/new" in line
    }
    assert len(hashes) == 2
    assert out[-1] == (
        "9 (variant, seed): 2 recorded, 2 can be copied from another record, 2 recorded under an older definition, "
        "3 to run: 5 distinct runs (config, seed) left"
    )
    new = next(line for line in out if line.startswith("plan/new seed 1:")).split("(config ")[1].rstrip(")")
    lock = root / "runs" / f"{new}-seed1.lock"  # a runner on it now: the line says so, the count stays
    lock.write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": "2026-12-17 09:00:00"}))
    try:
        assert (
            main(["experiment", "status", *files, "--results", str(root / "results"), "--runs", str(root / "runs")])
            == 0
        )
    finally:
        lock.unlink()
    busy = capsys.readouterr().out.splitlines()
    held = f"running now (pid {os.getpid()} on {socket.gethostname()} since 2026-12-17 09:00:00)"
    assert f"plan/new seed 1: {held} (config {new})" in busy
    assert busy[-1] == out[-1]


@pytest.mark.slow
def test_a_finished_training_elsewhere_is_scored_not_retrained_and_a_wrong_seed_is_refused(ran, tmp_path, monkeypatch):
    import yaml

    import bimapper.experiments.runner as runner

    root, exp, records, _ = ran
    src = root / "runs" / f"{records[0]['config_hash']}-seed0"
    runs = tmp_path / "runs"
    folder = runs / src.name
    shutil.copytree(src, folder)
    shutil.copytree(root / "runs" / "_cache", runs / "_cache")  # the rendered world: no need to render it again
    data = yaml.safe_load((folder / "config.yaml").read_text())
    data["data"]["synthetic"]["cache"], data["gt"]["cache"] = None, None  # as `bimapper train` leaves it
    (folder / "config.yaml").write_text(yaml.safe_dump(data))
    monkeypatch.setattr(runner, "train", lambda *a, **k: pytest.fail("a finished training must not run again"))
    [again] = run_experiment(exp, tmp_path / "results", runs, only=("bimapper",), seeds=(0,), echo=lambda _: None)
    assert {k: v for k, v in again["metrics"].items() if k != "checkpoint"} == {
        k: v for k, v in records[0]["metrics"].items() if k != "checkpoint"
    }
    shutil.move(folder, runs / f"{records[0]['config_hash']}-seed1")  # seed 0's training under seed 1's name
    with pytest.raises(ConfigError, match=r"a run of config \w+ seed 0, but the variant now gives \w+ seed 1"):
        run_experiment(exp, tmp_path / "results", runs, only=("bimapper",), seeds=(1,), echo=lambda _: None)


@pytest.mark.slow
def test_report_has_mean_std_n_and_the_paper_column(ran, capsys):
    root, exp, records, _ = ran
    md, png = report_experiment(exp, root / "results")
    text = md.read_text()
    assert "| variant | n | mIoU | paper mIoU | divider IoU | ped_crossing IoU | boundary IoU | divider CD |" in text
    mious = [100 * r["metrics"]["miou"] for r in records[:2]]
    import statistics

    cell = f"{statistics.fmean(mious):.1f} ± {statistics.stdev(mious):.1f}"
    assert f"| bimapper | 2 | {cell} | 40.0 |" in text and "| gv | 2 |" in text
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["experiment", "report", str(root / "tiny-table.yaml"), "--results", str(root / "results")]) == 0
    assert "wrote" in capsys.readouterr().out


def _write_records(exp, results, mious):
    """Hand-made records: ``mious[variant][seed]`` as every scored class's IoU (so the mIoU), the variant's
    real hash."""
    for name, by_seed in mious.items():
        for seed, miou in by_seed.items():
            classes = ["background", "divider", "ped_crossing", "boundary"]
            metrics = {"classes": classes, "class_set": "nuscenes-map", "iou": [0.9, miou, miou, miou], "miou": miou}
            record = {"seed": seed, "config_hash": config_hash(exp.config(exp.variant(name), seed)), "metrics": metrics}
            path = results / exp.name / name / f"seed{seed}.json"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(record))


def test_report_pairs_each_row_with_the_reference_seed_by_seed(tmp_path):
    (tmp_path / "tiny.yaml").write_text(TINY)
    (tmp_path / "paired.yaml").write_text(
        "base: tiny.yaml\nseeds: [0, 1, 2]\nreference: b\nvariants:\n  - {name: a, set: [model.channels=8]}\n"
        "  - {name: b}\n"
    )
    exp = load_experiment(tmp_path / "paired.yaml")
    mious = {"a": {0: 0.35, 1: 0.28, 2: 0.50}, "b": {0: 0.30, 1: 0.20}}  # b has no seed 2: two pairs
    _write_records(exp, tmp_path / "results", mious)
    text = report_experiment(exp, tmp_path / "results")[0].read_text()
    assert "| variant | n | mIoU | vs b (pairs) | 95% t-interval, verdict | divider IoU |" in text
    # a - b on seeds 0 and 1: +5.0 and +8.0 points -> 6.5 ± 2.1; a's own mIoU over its three seeds 37.7 ± 11.2;
    # the interval: 6.5 ± t(0.975, 1) 12.706 * 2.121 / sqrt(2) = ± 19.06 -> [-12.6, +25.6], over the floor: open
    assert "| a | 3 | 37.7 ± 11.2 | +6.5 ± 2.1 (2) | +6.5 [-12.6, +25.6] open: 5 seeds |" in text
    assert "| b | 2 | 25.0 ± 7.1 | reference | - |" in text
    (tmp_path / "bad.yaml").write_text("base: tiny.yaml\nreference: c\nvariants: [{name: a}]\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml\.reference: expected one of the variants \['a'\], got 'c'"):
        load_experiment(tmp_path / "bad.yaml")


def test_a_variants_own_reference_pairs_it_with_that_row(tmp_path):
    """Table 9's shape: each "+ LV" row against its own base model, not one reference for all."""
    (tmp_path / "tiny.yaml").write_text(TINY)
    (tmp_path / "t9.yaml").write_text(
        "base: tiny.yaml\nseeds: [0, 1]\nvariants:\n  - {name: a}\n"
        "  - {name: a_lv, set: [model.channels=8], reference: a}\n"
        "  - {name: b, set: [model.channels=12]}\n  - {name: b_lv, set: [model.channels=6], reference: b}\n"
    )
    exp = load_experiment(tmp_path / "t9.yaml")
    mious = {"a": {0: 0.20, 1: 0.30}, "a_lv": {0: 0.26, 1: 0.40}, "b": {0: 0.25, 1: 0.22}, "b_lv": {0: 0.24}}
    _write_records(exp, tmp_path / "results", mious)
    text = report_experiment(exp, tmp_path / "results")[0].read_text()
    assert "| variant | n | mIoU | vs reference (pairs) | 95% t-interval, verdict | divider IoU |" in text
    # a_lv - a: +6.0 and +10.0 points -> +8.0 ± 2.8; b_lv - b on seed 0 only: -1.0
    assert "| a | 2 | 25.0 ± 7.1 | reference | - |" in text
    assert "| a_lv | 2 | 33.0 ± 9.9 | +8.0 ± 2.8 (2) vs a | +8.0 [-17.4, +33.4] open: 5 seeds |" in text
    assert "| b_lv | 1 | 24.0 | -1.0 (1) vs b | -1.0 one seed |" in text
    assert "| b | 2 | 23.5 ± 2.1 | reference | - |" in text
    (tmp_path / "bad.yaml").write_text("base: tiny.yaml\nvariants: [{name: a}, {name: c, reference: c}]\n")
    with pytest.raises(ConfigError, match=r"variants\[1\]\.reference \(c\): expected one of \['a'\], got 'c'"):
        load_experiment(tmp_path / "bad.yaml")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("base: tiny-cpu\nvariants: []\n", r"expected a non-empty list of distinctly named variants"),
        ("base: tiny-cpu\nvariants: [{name: a}, {name: a}]\n", r"distinctly named"),
        ("base: tiny-cpu\nseeds: [-1]\nvariants: [{name: a}]\n", r"seeds: expected a non-empty list of seeds >= 0"),
        ("base: tiny-cpu\nvariants: [{name: a, sett: []}]\n", r"variants\[0\] \(a\): unknown key\(s\) \['sett'\]"),
        ("base: tiny-cpu\nvariants: [{name: a/b}]\n", r"variants\[0\]\.name: letters, digits and -_\. only"),
        ("base: tiny-cpu\nvariants: [{name: a, set: [model.chanels=3]}]\n", r"variant a: model\.chanels: unknown key"),
        ("variants: [{name: a}]\n", r"missing key 'base'"),
        (
            "base: tiny-cpu\nvariants: [{name: a}]\nrobustness: {suites: [rig]}\n",
            r"robustness\.suites: expected some of",
        ),
        ("base: tiny-cpu\nvariants: [{name: a}]\nrobustness: {limit: 0}\n", r"robustness\.limit: expected a number"),
    ],
)
def test_bad_experiment_files_name_the_key(tmp_path, text, message):
    (tmp_path / "e.yaml").write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_experiment(tmp_path / "e.yaml")


def test_config_hash_names_what_differs_from_the_defaults_not_the_schema_size():
    from bimapper.config import load_config, with_overrides
    from bimapper.experiments import config_hash

    cfg = load_config("synthetic-demo")
    # a key set to its default is the same run: so is a config written before that key existed
    assert config_hash(with_overrides(cfg, ["camplane.surface=camera", "data.augment.enabled=false"])) == config_hash(
        cfg
    )
    assert config_hash(with_overrides(cfg, ["seed=7", "name=other"])) == config_hash(cfg)
    assert config_hash(with_overrides(cfg, ["camplane.surface=ground"])) != config_hash(cfg)
    assert config_hash(with_overrides(cfg, ["model.channels=16"])) != config_hash(cfg)


def test_robustness_summary_keeps_each_rows_miou_and_drop_and_mrr_by_hand():
    from bimapper.experiments.runner import robustness_summary
    from bimapper.experiments.spec import RobustnessPlan

    nominal = {"miou": 0.4, "iou": {"a": 0.4}, "samples": 3}
    record = {
        "nominal": nominal,
        "rigs": [
            {"rig": "r1", "miou": 0.3, "drop": -0.1, "iou": {}},
            {"rig": "r2", "miou": 0.4, "drop": 0.0, "iou": {}},
        ],
        "calibration": [{"kind": "yaw", "unit": "deg", "scope": "rig", "magnitude": 2.0, "miou": 0.2, "drop": -0.2}],
        "corruptions": [
            {"corruption": "fog", "severity": s, "miou": m, "drop": m - 0.4, "iou": {}}
            for s, m in ((1, 0.4), (2, 0.2), (3, 0.0))
        ]
        + [{"corruption": "snow", "severity": s, "miou": 0.4, "drop": 0.0, "iou": {}} for s in (1, 2, 3)],
    }
    out = robustness_summary(record, RobustnessPlan(("rigs", "calibration", "corruptions"), 3))
    assert out["suites"] == ["rigs", "calibration", "corruptions"] and out["limit"] == 3 and out["samples"] == 3
    assert out["rigs"] == [{"rig": "r1", "miou": 0.3, "drop": -0.1}, {"rig": "r2", "miou": 0.4, "drop": 0.0}]
    assert out["mean_rig_drop"] == pytest.approx(-0.05)
    assert out["calibration"] == [{"kind": "yaw", "scope": "rig", "magnitude": 2.0, "miou": 0.2, "drop": -0.2}]
    assert out["mRR"] == pytest.approx((0.6 / 1.2 + 1.0) / 2)  # fog: (0.4 + 0.2 + 0) / (3 x 0.4); snow: 1
    skipped = robustness_summary({"nominal": nominal, "rigs": {"skipped": "no renderer"}}, RobustnessPlan())
    assert skipped["rigs_skipped"] == "no renderer" and "rigs" not in skipped


def _report_with_vectors(tmp_path, vector) -> str:
    """The report of a one-variant experiment whose two records carry ``vector(ap)`` (ap 0.25 / 0.15)."""
    (tmp_path / "tiny.yaml").write_text(TINY)
    (tmp_path / "v.yaml").write_text("base: tiny.yaml\nseeds: [0, 1]\nvariants:\n  - {name: a}\n")
    exp = load_experiment(tmp_path / "v.yaml")
    _write_records(exp, tmp_path / "results", {"a": {0: 0.30, 1: 0.20}})
    for seed, ap in ((0, 0.25), (1, 0.15)):
        path = tmp_path / "results" / "v" / "a" / f"seed{seed}.json"
        record = json.loads(path.read_text())
        record["metrics"]["vector"] = vector(ap)
        path.write_text(json.dumps(record))
    return report_experiment(exp, tmp_path / "results")[0].read_text()


def test_report_adds_the_vector_map_column_when_records_carry_it(tmp_path):
    text = _report_with_vectors(tmp_path, lambda ap: {"map": ap})
    assert "| variant | n | mIoU | divider IoU | ped_crossing IoU | boundary IoU | vector mAP |" in text
    assert "| a | 2 | 25.0 ± 7.1 | 25.0 ± 7.1 | 25.0 ± 7.1 | 25.0 ± 7.1 | 20.0 ± 7.1 |" in text


def test_report_adds_the_vector_table_with_both_aps_and_the_source(tmp_path):
    def vector(ap):
        return {
            "map": ap + 0.05,
            "ap_class": {"divider": ap, "ped_crossing": None, "boundary": ap + 0.1},
            "ap": {"divider": {"0.5": ap, "1": 0.5, "1.5": 0.6}, "ped_crossing": {}, "boundary": {"0.5": ap + 0.1}},
            "thresholds": [0.5, 1.0, 1.5],
            "source": "heads",
            "hdmapnet": {"map": ap / 2},
            "vectoriser": {"map": ap - 0.05},
        }

    text = _report_with_vectors(tmp_path, vector)
    head = "| variant | n | source | divider AP | ped_crossing AP | boundary AP | mAP |"
    assert head + " mAP@0.5 m | mAP@1 m | mAP@1.5 m | HDMapNet mAP |" in text
    # a class with no ground truth is "-"; at 0.5 m the mean of divider and boundary's;
    # HDMapNet's 12.5 / 7.5; the vectoriser on the same logits 20 / 10
    row = "| a | 2 | heads | 20.0 ± 7.1 | - | 30.0 ± 7.1 | 25.0 ± 7.1 | 25.0 ± 7.1 | 50.0 ± 0.0 | 60.0 ± 0.0 |"
    assert row + " 10.0 ± 3.5 | 15.0 ± 7.1 |" in text


def test_a_robustness_plan_can_name_the_corruptions_and_a_record_covers_it_only_with_them(tmp_path):
    from bimapper.experiments.runner import _covers
    from bimapper.experiments.spec import RobustnessPlan

    (tmp_path / "tiny.yaml").write_text(TINY)
    text = "base: tiny.yaml\nseeds: [0]\nrobustness: {suites: [corruptions], corruptions: [frame_lost, camera_crash]}\n"
    (tmp_path / "c.yaml").write_text(text + "variants:\n  - {name: a}\n")
    plan = load_experiment(tmp_path / "c.yaml").robustness
    assert plan.corruptions == ("frame_lost", "camera_crash")
    assert plan.as_dict() == {"suites": ["corruptions"], "limit": 40, "corruptions": ["frame_lost", "camera_crash"]}
    assert RobustnessPlan(("rigs",), 40).as_dict() == {"suites": ["rigs"], "limit": 40}  # older plans read the same
    rows = [{"corruption": c, "severity": 1, "miou": 0.2, "drop": 0.0} for c in ("frame_lost", "camera_crash")]
    assert _covers({"suites": ["corruptions"], "limit": 40, "corruptions": rows}, plan)
    assert not _covers({"suites": ["corruptions"], "limit": 40, "corruptions": rows[:1]}, plan)
    assert not _covers({"suites": ["corruptions"], "limit": 40, "corruptions": rows}, RobustnessPlan(("corruptions",)))
    (tmp_path / "bad.yaml").write_text(
        "base: tiny.yaml\nseeds: [0]\nrobustness: {suites: [rigs], corruptions: [fog]}\nvariants:\n  - {name: a}\n"
    )
    with pytest.raises(ConfigError, match="robustness.corruptions: a subset of"):
        load_experiment(tmp_path / "bad.yaml")


REPO_EXPERIMENTS = sorted((Path(__file__).resolve().parents[1] / "experiments").glob("*.yaml"))


@pytest.mark.parametrize("path", REPO_EXPERIMENTS, ids=lambda p: p.stem)
def test_every_committed_experiment_file_resolves_every_variant_with_distinct_configs(path):
    exp = load_experiment(path)
    hashes = {}
    for v in exp.variants:
        cfg = exp.config(v, exp.seeds[0])  # raises ConfigError naming the variant and key on a bad file
        assert cfg.seed == exp.seeds[0]
        hashes.setdefault(config_hash(cfg), []).append(v.name)
    # two rows of one experiment with one configuration would train once and read as two results
    assert all(len(names) == 1 for names in hashes.values()), hashes


def test_the_wide_temporal_rows_use_the_100_by_50_grid():
    exp = load_experiment(Path(__file__).resolve().parents[1] / "experiments" / "temporal.yaml")
    wide = exp.config(exp.variant("ipm_cb-wide-memory"), 0)
    assert (wide.grid.xbound, wide.grid.ybound) == ((-50.0, 50.0, 0.25), (-25.0, 25.0, 0.25))
    assert wide.model.temporal.enabled
    assert exp.reference_of(exp.variant("bimapper-wide-memory")) == "bimapper-wide"

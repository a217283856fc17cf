"""Running an experiment: every (variant, seed) trained and evaluated once, resumably.

Each finished run leaves a small result record, ``RESULTS/<experiment>/<variant>/seed<k>.json``
(the metrics, the config hash, package version, git commit, wall time and the command that
regenerates it), meant to be committed; its run folder (``RUNS/<config hash>-seed<k>``, checkpoints
and logs) is not. A second invocation skips runs whose record exists, continues a run from its last
checkpoint, evaluates a run whose training finished but whose record is missing, and refuses a record
made by another definition of the variant (config hash). Runs are identified by (config hash, seed),
so a configuration that appears in several experiments (Bi-Mapper's default in Tables 1, 3-7) is
trained once: its record is copied (``shared_from``) into every experiment that has it. An experiment
with a ``robustness`` plan (``calibration-shift``) also runs those suites on each run's checkpoint
and keeps their summary in the record (``robustness``).
"""

from __future__ import annotations

import hashlib
import json
import statistics
import subprocess
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bimapper import __version__
from bimapper.config import Config, config_to_yaml, load_config, with_absolute_paths, with_overrides
from bimapper.config.io import variant_reference
from bimapper.engine.evaluate import evaluate_checkpoint
from bimapper.engine.module import read_checkpoint
from bimapper.engine.prepare import prepare_ground_truth
from bimapper.engine.run_folder import lock_holder, run_lock
from bimapper.engine.train import train
from bimapper.errors import ConfigError
from bimapper.experiments.records import RecordError, read_record, seal
from bimapper.experiments.spec import Experiment, RobustnessPlan, Variant, config_hash
from bimapper.files import inside, write_text_atomic
from bimapper.machine import describe_machine
from bimapper.robustness.corruptions import CORRUPTIONS
from bimapper.synthetic.cache import render_split
from bimapper.synthetic.cache_info import render_settings
from bimapper.synthetic.export.cached import cam2bev_export_folder, ensure_cam2bev_export

__all__ = ["lock_holder", "record_path", "run_experiment", "run_folder", "run_lock", "shareable_record"]


def record_path(results: Path, exp: Experiment, variant: str, seed: int) -> Path:
    """``results/<experiment>/<variant>/seed<k>.json`` (never outside ``results``)."""
    path = results / exp.name / variant / f"seed{seed}.json"
    inside(results, path.relative_to(results), "result record")
    return path


def run_folder(runs: Path, wanted: str, seed: int) -> Path:
    """The run folder of (config hash, seed); its lock sits beside it."""
    return runs / f"{wanted}-seed{seed}"


# Result records and documentation do not change what a run computes: edits to them (a session
# committing records while the next run trains) do not make the code dirty.
_NOT_CODE = (":(top,exclude)results", ":(top,exclude)docs")


def _git_commit(here: Path | None = None) -> tuple[str | None, bool | None]:
    """(commit, dirty) of the checkout ``here`` (default: the one this package runs from), or
    (None, None) outside a git checkout; dirty: uncommitted changes to tracked files outside
    ``results/`` and ``docs/``."""
    here = here or Path(__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, check=True).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        status = git("status", "--porcelain", "--untracked-files=no", "--", ":/", *_NOT_CODE)
    except (OSError, subprocess.CalledProcessError):
        return None, None
    return commit, bool(status)


def _with_caches(cfg: Config, runs: Path) -> Config:
    """Shared render and GT caches for the experiment's synthetic runs (unless the config names its own):
    one render cache per (seed, data settings), checked against its recorded settings on use. A
    Cam2BEV run without a ``data.root`` reads the synthetic world's Cam2BEV export (one per settings)."""
    if cfg.data.dataset == "cam2bev" and cfg.data.root is None:
        return with_overrides(cfg, [f"data.root={cam2bev_export_folder(cfg, runs / '_cache')}"])
    if cfg.data.dataset != "synthetic":
        return cfg
    sets = []
    if cfg.data.synthetic.cache is None:
        sets.append(f"data.synthetic.cache={runs / '_cache' / f'seed{cfg.seed}-{_render_key(cfg)}'}")
    if cfg.gt.cache is None:
        sets.append(f"gt.cache={runs / '_cache' / 'gt'}")
    return with_overrides(cfg, sets)


def _render_key(cfg: Config) -> str:
    """A short hash of what changes the rendered samples of every split (seed, rig, sizes, ...)."""
    settings = {split: render_settings(cfg, split) for split in ("train", "val", "test")}
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:12]


def _write_json(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(data, indent=1) + "\n", "result record")


def _check_record(path: Path, wanted: str) -> dict[str, Any]:
    record = read_record(path)
    if record.get("config_hash") != wanted:
        raise ConfigError(
            f"{path}: recorded with config {record.get('config_hash')}, but the variant now gives {wanted}: its "
            "definition (or a config it builds on) changed; delete the record and its run folder to run it again, "
            "or give the changed variant a new name"
        )
    return record


def _shared(results: Path, wanted: str, seed: int) -> tuple[Path, dict[str, Any]] | None:
    """A record of the same configuration and seed in any experiment under ``results`` (unreadable or
    inconsistent records of other experiments are skipped with a warning naming them: they must not
    block this one)."""
    for path in sorted(results.glob(f"*/*/seed{seed}.json")):
        try:
            record = read_record(path)
        except RecordError as exc:
            warnings.warn(f"skipped: {exc}", stacklevel=2)
            continue
        if record.get("config_hash") == wanted and "shared_from" not in record:
            return path, record
    return None


def _covers(summary: dict[str, Any], plan: RobustnessPlan) -> bool:
    if summary.get("limit") != plan.limit or not set(plan.suites) <= set(summary.get("suites", [])):
        return False
    if "corruptions" not in plan.suites:
        return True
    have = {r["corruption"] for r in summary.get("corruptions", [])}
    return set(plan.corruptions or CORRUPTIONS) <= have


def _carries(metrics: dict[str, Any], key: str) -> bool:
    node: Any = metrics
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def shareable_record(
    results: Path, wanted: str, seed: int, plan: RobustnessPlan | None, require: tuple[str, ...] = ()
) -> tuple[Path, dict[str, Any]] | None:
    """A record of this configuration and seed that a run of an experiment with ``plan`` can copy: one
    without the plan's robustness rows, or without a metric in ``require`` (dotted keys of its
    ``metrics``, e.g. ``vector.hdmapnet``: a record made before that metric), cannot (the run folder is
    scored then, trained again if gone)."""
    shared = _shared(results, wanted, seed)
    if shared is None:
        return None
    if plan is not None and not _covers(shared[1].get("robustness", {}), plan):
        return None
    if not all(_carries(shared[1].get("metrics", {}), key) for key in require):
        return None
    return shared


def _run_identity(cfg: Config) -> str:
    """A run folder's identity: its config hash without the cache locations (a cache is checked against
    its recorded settings on use, so where it lives does not change the run)."""
    return config_hash(with_overrides(cfg, ["data.synthetic.cache=null", "gt.cache=null"]))


def _trained_epochs(run_dir: Path, cfg: Config) -> int | None:
    """Finished epochs of an existing run folder of this definition and seed (None: no checkpoint yet)."""
    last = run_dir / "checkpoints" / "last.ckpt"
    if not last.is_file():
        return None
    stored = load_config(run_dir / "config.yaml")
    have, wanted = _run_identity(stored), _run_identity(cfg)
    if have != wanted or stored.seed != cfg.seed:
        raise ConfigError(
            f"{run_dir}: a run of config {have} seed {stored.seed}, but the variant now gives {wanted} seed "
            f"{cfg.seed}; delete the folder to start again"
        )
    return int(read_checkpoint(last)["epoch"]) + 1


def _start_checkpoint(exp: Experiment, cfg: Config, runs: Path, seed: int) -> Path | None:
    """The checkpoint a ``train.init_from: variant:NAME`` run starts from: NAME's finished run of the
    same seed under ``runs`` (:meth:`Experiment.config` put its hash after the ``@``); None for any
    other ``init_from`` (a file, which :func:`~bimapper.engine.train.train` reads itself)."""
    ref = variant_reference(cfg.train.init_from)
    if ref is None:
        return None
    name, start = ref.split("@")
    start_cfg = exp.config(exp.variant(name), seed)
    run_dir = run_folder(runs, start, seed)
    done = _trained_epochs(run_dir, with_absolute_paths(start_cfg)) or 0  # its folder of another config: refused
    last, wanted = run_dir / "checkpoints" / "last.ckpt", start_cfg.train.epochs
    if done < wanted:
        raise ConfigError(
            f"experiment {exp.name}: train.init_from {cfg.train.init_from!r} needs variant {name}'s finished run "
            f"of seed {seed} ({last}: {'epoch ' + str(done) + ' of ' + str(wanted) if done else 'missing'}); "
            f"run `bimapper experiment run {exp.path} --only {name} --seeds {seed}` first; where {name} seed {seed} is "
            "already recorded (made on another machine, or shared from another experiment: no run folder here), "
            f"train it again without touching the record: add `--results EMPTY_DIR --runs {runs}`"
        )
    return last


def robustness_summary(record: dict[str, Any], plan: RobustnessPlan) -> dict[str, Any]:
    """The part of a ``robustness.json`` record kept in a result record: nominal mIoU, then per rig,
    calibration error and corruption the mIoU and its paired drop (fractions, like ``metrics``)."""
    from bimapper.robustness import resilience

    out: dict[str, Any] = {**plan.as_dict(), "samples": record["nominal"]["samples"], "nominal": record["nominal"]}
    if isinstance(record.get("rigs"), list):
        out["rigs"] = [{"rig": r["rig"], "miou": r["miou"], "drop": r["drop"]} for r in record["rigs"]]
        out["mean_rig_drop"] = statistics.fmean(r["drop"] for r in record["rigs"])
    elif "rigs" in record:
        out["rigs_skipped"] = record["rigs"]["skipped"]
    if "calibration" in record:
        keys = ("kind", "scope", "magnitude", "miou", "drop")
        out["calibration"] = [{k: r[k] for k in keys} for r in record["calibration"]]
    if "corruptions" in record:
        out["corruptions"] = [
            {k: r[k] for k in ("corruption", "severity", "miou", "drop")} for r in record["corruptions"]
        ]
        out["mRR"] = resilience(record)["mRR"]
    return out


def _robustness(run_dir: Path, plan: RobustnessPlan, split: str, echo: Callable[[str], None]) -> dict[str, Any]:
    from bimapper.engine.predict import Predictor
    from bimapper.robustness import RobustnessOptions, run_robustness, write_report

    checkpoint = run_dir / "checkpoints" / "last.ckpt"
    predictor = Predictor.from_checkpoint(checkpoint)
    options = RobustnessOptions(plan.suites, split, plan.limit, corruptions=plan.corruptions)
    record = run_robustness(
        predictor, options, run_dir / "robustness", log=lambda m: echo(f"  {m}"), checkpoint=str(checkpoint)
    )
    write_report(record, run_dir / "robustness")
    return robustness_summary(record, plan)


def _prepare_data(cfg: Config, split: str, workers: int, runs: Path) -> None:
    if cfg.data.dataset == "cam2bev" and Path(cfg.data.root) == cam2bev_export_folder(cfg, runs / "_cache"):
        ensure_cam2bev_export(cfg, runs / "_cache")
    if cfg.data.dataset == "synthetic" and cfg.data.synthetic.cache is not None:
        for s in ("train", split):
            render_split(cfg, s, cfg.data.synthetic.cache, workers)
    if cfg.gt.cache is not None and cfg.data.dataset != "cam2bev":
        for s in ("train", split):
            prepare_ground_truth(cfg, s, workers)


def _run_one(
    exp: Experiment,
    variant: Variant,
    seed: int,
    cfg: Config,
    wanted: str,
    runs: Path,
    workers: int,
    echo: Callable[[str], None],
) -> dict[str, Any]:
    resolved = config_to_yaml(cfg)  # the variant's own config, the one ``wanted`` hashes
    cfg = _with_caches(cfg, runs)  # wanted: the hash of the variant's own config, before the caches
    run_dir = run_folder(runs, wanted, seed)
    start = time.perf_counter()
    commit, dirty = _git_commit()  # the code that runs: a checkout may move on during a long run
    epochs = _trained_epochs(run_dir, with_absolute_paths(cfg))  # before rendering: a wrong folder fails fast
    to_train = epochs is None or epochs < cfg.train.epochs
    start_from = _start_checkpoint(exp, cfg, runs, seed) if to_train else None
    _prepare_data(cfg, exp.split, workers, runs)
    if to_train:
        resume = None if epochs is None else str(run_dir / "checkpoints" / "last.ckpt")
        if resume:
            echo(f"  resuming after epoch {epochs} of {cfg.train.epochs} from {resume}")
        # force: a folder killed before epoch 0 ended
        train(cfg, run_dir, resume=resume, force=resume is None, init_from=start_from)
    trained = time.perf_counter()
    metrics = evaluate_checkpoint(run_dir / "checkpoints" / "last.ckpt", split=exp.split, out_dir=run_dir / "eval")
    robustness = _robustness(run_dir, exp.robustness, exp.split, echo) if exp.robustness else None
    record = {
        "experiment": exp.name,
        "variant": variant.name,
        "seed": seed,
        "config_hash": wanted,
        "bimapper": __version__,
        "git_commit": commit,
        "git_dirty": dirty,
        "machine": describe_machine(),
        "config": resolved,
        "wall_time_s": round(time.perf_counter() - start, 1),
        "train_time_s": round(trained - start, 1),
        "command": f"bimapper experiment run {exp.path} --only {variant.name} --seeds {seed}",
        "metrics": {k: v for k, v in metrics.items() if k != "report"},
    }
    if robustness is not None:
        record["robustness"] = robustness
    return record


def run_experiment(
    exp: Experiment,
    results: str | Path = "results",
    runs: str | Path = "runs/experiments",
    seeds: tuple[int, ...] | None = None,
    only: tuple[str, ...] | None = None,
    workers: int = 2,
    echo: Callable[[str], None] = print,
) -> list[dict[str, Any]]:
    """Run every (variant, seed) of ``exp`` not yet recorded (``only``: these variants; ``seeds``:
    these seeds instead of the file's); returns the records, old and new, in run order."""
    results, runs = Path(results), Path(runs).resolve()
    variants = [exp.variant(name) for name in only] if only else list(exp.variants)
    jobs = [(v, s) for v in variants for s in (seeds or exp.seeds)]
    records, times = [], []
    for i, (variant, seed) in enumerate(jobs, 1):
        cfg = exp.config(variant, seed)
        path, wanted = record_path(results, exp, variant.name, seed), config_hash(cfg)
        if path.is_file():
            records.append(_check_record(path, wanted))
            times.append(records[-1]["wall_time_s"])
            echo(f"[{i}/{len(jobs)}] {exp.name}/{variant.name} seed {seed}: recorded in {path}, skipped")
            continue
        shared = shareable_record(results, wanted, seed, exp.robustness, exp.require)
        if shared is not None:
            record = {**shared[1], "experiment": exp.name, "variant": variant.name, "shared_from": str(shared[0])}
            record["command"] = f"bimapper experiment run {exp.path} --only {variant.name} --seeds {seed}"
            record = seal(record)
            _write_json(path, record)
            records.append(record)
            echo(f"[{i}/{len(jobs)}] {exp.name}/{variant.name} seed {seed}: the same run as {shared[0]}, shared")
            continue
        left = len(jobs) - i + 1
        eta = f", about {statistics.median(times) * left / 60:.0f} min left" if times else ""
        echo(f"[{i}/{len(jobs)}] {exp.name}/{variant.name} seed {seed}: running (config {wanted}{eta})")
        with run_lock(run_folder(runs, wanted, seed)):
            record = seal(_run_one(exp, variant, seed, cfg, wanted, runs, workers, echo))
        _write_json(path, record)
        records.append(record)
        times.append(record["wall_time_s"])
        m = record["metrics"]
        echo(f"  mIoU {100 * m['miou']:.1f} in {record['wall_time_s'] / 60:.1f} min; wrote {path}")
    return records

"""Which (variant, seed) of one or more experiments are recorded, can be copied from another
experiment's record, or still need a run, and how many distinct trainings that is (runs are
identified by config hash and seed, so one training can serve several files)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bimapper.experiments.records import read_record
from bimapper.experiments.runner import lock_holder, record_path, run_folder, shareable_record
from bimapper.experiments.spec import Experiment, config_hash

__all__ = ["RunState", "experiment_status", "status_lines"]


@dataclass(frozen=True)
class RunState:
    experiment: str
    variant: str
    seed: int
    config_hash: str
    state: str  # "recorded", "stale" (recorded under another definition), "shared" or "to run"
    source: str = ""  # the record a "shared" run would be copied from
    running: str = ""  # "pid N on HOST since T" while a runner holds the run folder's lock


def _running(run_dir: Path) -> str:
    holder = lock_holder(run_dir)
    return f"pid {holder['pid']} on {holder.get('host')} since {holder.get('started')}" if holder else ""


def experiment_status(
    exps: list[Experiment], results: str | Path = "results", runs: str | Path = "runs/experiments"
) -> list[RunState]:
    results, runs = Path(results), Path(runs)
    rows = []
    for exp in exps:
        for v in exp.variants:
            for seed in exp.seeds:
                wanted = config_hash(exp.config(v, seed))
                path = record_path(results, exp, v.name, seed)
                if path.is_file():
                    same = read_record(path)["config_hash"] == wanted
                    rows.append(RunState(exp.name, v.name, seed, wanted, "recorded" if same else "stale"))
                    continue
                shared = shareable_record(results, wanted, seed, exp.robustness, exp.require)
                if shared is not None:
                    rows.append(RunState(exp.name, v.name, seed, wanted, "shared", str(shared[0])))
                else:
                    busy = _running(run_folder(runs, wanted, seed))
                    rows.append(RunState(exp.name, v.name, seed, wanted, "to run", running=busy))
    return rows


def status_lines(rows: list[RunState]) -> list[str]:
    """One line per (experiment, variant, seed), then the totals."""
    lines = []
    for r in rows:
        state = f"running now ({r.running})" if r.running else r.state + (f" from {r.source}" if r.source else "")
        lines.append(f"{r.experiment}/{r.variant} seed {r.seed}: {state} (config {r.config_hash})")
    count = {s: sum(r.state == s for r in rows) for s in ("recorded", "shared", "stale", "to run")}
    # a running training is still to run (counted); a training serves every row of its (config, seed); one
    # also needed for a shared row's robustness is counted once
    trainings = {(r.config_hash, r.seed) for r in rows if r.state in ("to run", "stale")}
    lines.append(
        f"{len(rows)} (variant, seed): {count['recorded']} recorded, {count['shared']} can be copied from another "
        f"record, {count['stale']} recorded under an older definition, {count['to run']} to run: "
        f"{len(trainings)} distinct runs (config, seed) left"
    )
    return lines

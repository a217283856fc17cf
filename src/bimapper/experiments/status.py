"""Which (variant, seed) of one or more experiments are recorded, can be copied from another
experiment's record, or still need a run, and how many distinct trainings that is (runs are
identified by config hash and seed, so one training can serve several files)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from bimapper.experiments.runner import record_path, shareable_record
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


def experiment_status(exps: list[Experiment], results: str | Path = "results") -> list[RunState]:
    results = Path(results)
    rows = []
    for exp in exps:
        for v in exp.variants:
            for seed in exp.seeds:
                wanted = config_hash(exp.config(v, seed))
                path = record_path(results, exp, v.name, seed)
                if path.is_file():
                    same = json.loads(path.read_text()).get("config_hash") == wanted
                    rows.append(RunState(exp.name, v.name, seed, wanted, "recorded" if same else "stale"))
                    continue
                shared = shareable_record(results, wanted, seed, exp.robustness)
                if shared is not None:
                    rows.append(RunState(exp.name, v.name, seed, wanted, "shared", str(shared[0])))
                else:
                    rows.append(RunState(exp.name, v.name, seed, wanted, "to run"))
    return rows


def status_lines(rows: list[RunState]) -> list[str]:
    """One line per (experiment, variant, seed), then the totals."""
    lines = []
    for r in rows:
        extra = f" from {r.source}" if r.source else ""
        lines.append(f"{r.experiment}/{r.variant} seed {r.seed}: {r.state}{extra} (config {r.config_hash})")
    count = {s: sum(r.state == s for r in rows) for s in ("recorded", "shared", "stale", "to run")}
    # a training serves every row of its (config, seed); one also needed for a shared row's robustness is counted once
    trainings = {(r.config_hash, r.seed) for r in rows if r.state in ("to run", "stale")}
    lines.append(
        f"{len(rows)} (variant, seed): {count['recorded']} recorded, {count['shared']} can be copied from another "
        f"record, {count['stale']} recorded under an older definition, {count['to run']} to run: "
        f"{len(trainings)} distinct runs (config, seed) left"
    )
    return lines

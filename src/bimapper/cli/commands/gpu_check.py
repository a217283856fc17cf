"""``bimapper gpu-check``: the GPU path in one short run (docs/PERFORMANCE.md, "The GPU check")."""

from __future__ import annotations

import argparse
import json

from bimapper.cli.registry import command


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--work", default="runs/gpu-check", help="folder for the rendered world, export and runs")
    parser.add_argument("--dry-run", action="store_true", help="every stage on the CPU with the tiny preset (CI)")
    parser.add_argument("--steps", type=int, help="training steps per model (default 200; dry run 3)")
    parser.add_argument(
        "--stage-limit", type=float, default=60.0, help="seconds per stage; eval and latency get twice (default 60)"
    )
    parser.add_argument("--stages", default="train,nuscenes,eval,latency,ddp", help="comma-separated stages")
    parser.add_argument("--json", help="also write the table's rows to this JSON file")


@command(
    "gpu-check", "Train, evaluate, time and DDP-run on one GPU in a few minutes; one table (--dry-run: CPU)", _arguments
)
def run(args: argparse.Namespace) -> int:
    from bimapper.bench.gpu import STAGES, run_gpu_check
    from bimapper.errors import ConfigError

    stages = tuple(s.strip() for s in args.stages.split(",") if s.strip())
    unknown = sorted(set(stages) - set(STAGES))
    if unknown:
        raise ConfigError(f"--stages: {unknown} unknown; stages: {', '.join(STAGES)}")
    ok, table, rows = run_gpu_check(args.work, args.dry_run, args.steps, args.stage_limit, stages)
    print(table)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2, default=str)
    return 0 if ok else 1

"""``bimapper experiment run|report|status``: the paper's tables as resumable, seeded experiments."""

from __future__ import annotations

import argparse

from bimapper.cli.registry import command
from bimapper.errors import ConfigError


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "action",
        choices=["run", "report", "status"],
        help="run the missing runs, write the report, or list what is recorded and what is left",
    )
    parser.add_argument("file", nargs="+", help="experiment YAML (experiments/*.yaml); status takes several")
    parser.add_argument("--seeds", help="comma-separated seeds instead of the file's, e.g. 0,1,2")
    parser.add_argument("--only", help="comma-separated variant names")
    parser.add_argument("--results", default="results", help="result records folder (default: results)")
    parser.add_argument("--runs", default="runs/experiments", help="run folders (default: runs/experiments)")
    parser.add_argument("--workers", type=int, default=2, help="rendering / ground-truth processes")


def _ints(text: str) -> tuple[int, ...]:
    try:
        seeds = tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise ConfigError(f"--seeds: expected comma-separated integers, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise ConfigError(f"--seeds: expected seeds >= 0, got {text!r}")
    return seeds


@command("experiment", "Run an experiment's variants x seeds resumably, or report them with error bars", _arguments)
def run(args: argparse.Namespace) -> int:
    from bimapper.experiments import load_experiment, report_experiment, run_experiment
    from bimapper.experiments.status import experiment_status, status_lines

    if args.action == "status":
        exps = [load_experiment(f) for f in args.file]
        print("\n".join(status_lines(experiment_status(exps, args.results, args.runs))))
        return 0
    if len(args.file) != 1:
        raise ConfigError(f"experiment {args.action}: one experiment file at a time, got {len(args.file)}")
    exp = load_experiment(args.file[0])
    if args.action == "run":
        only = tuple(n.strip() for n in args.only.split(",") if n.strip()) if args.only else None
        seeds = _ints(args.seeds) if args.seeds else None
        records = run_experiment(exp, args.results, args.runs, seeds, only, args.workers)
        print(f"{len(records)} runs recorded under {args.results}/{exp.name}/")
    md, png = report_experiment(exp, args.results)
    print(md.read_text())
    print(f"wrote {md} and {png}")
    return 0

"""``bimapper train`` and ``bimapper eval``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command


def _train_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--out", help="run folder (default: runs/<name>-<time>)")
    parser.add_argument("--resume", help="checkpoint to resume from (optimizer, scheduler, epoch, RNG)")
    parser.add_argument(
        "--force", action="store_true", help="delete the run already in --out (config, checkpoints, logs) first"
    )
    parser.add_argument(
        "--budget",
        type=float,
        default=1.0,
        help="training-budget factor: K times the training samples seen (synthetic: K x the training scenes and "
        "samples per epoch; docs/training.md)",
    )


@command("train", "Train a model (Lightning; CPU, GPU, multi-GPU DDP)", _train_arguments)
def run_train(args: argparse.Namespace) -> int:
    from bimapper.config.budget import with_budget
    from bimapper.engine import train

    cfg = with_budget(config_from_args(args), args.budget)
    out = Path(args.out or f"runs/{cfg.name}-{time.strftime('%Y%m%d-%H%M%S')}")
    trainer, _ = train(cfg, out, resume=args.resume, force=args.force)
    print(f"trained {trainer.current_epoch} epochs; checkpoints in {out / 'checkpoints'}")
    return 0


def _eval_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", help="checkpoint file (its config is used)")
    add_config_arguments(parser)
    parser.add_argument("--split", default="val", choices=["train", "val", "test"])
    parser.add_argument("--out", required=True, help="folder for metrics.json and metrics.md")
    parser.add_argument("--limit", type=int, help="evaluate the first N samples only")
    parser.add_argument("--gt-as-pred", action="store_true", help="protocol self-check: IoU 1, CD 0")
    parser.add_argument("--device", default="cpu", help="torch device for the model, e.g. cuda or cuda:1 (default cpu)")
    parser.add_argument(
        "--precision",
        default="auto",
        choices=["auto", "bf16", "fp32"],
        help="auto: bf16 autocast on a GPU, as training; fp32 elsewhere",
    )
    parser.add_argument(
        "--memory",
        default="carry",
        choices=["carry", "reset"],  # bimapper.engine.evaluate.MEMORY_MODES (not imported: torch)
        help="a temporal model: carry its state through the split in order (default), or restart it at "
        "every frame (what the memory adds at inference is the difference)",
    )


@command("eval", "Evaluate a checkpoint with the paper's protocol (IoU, Chamfer)", _eval_arguments)
def run_eval(args: argparse.Namespace) -> int:
    from bimapper.engine.evaluate import evaluate, evaluate_checkpoint

    if args.checkpoint:
        m = evaluate_checkpoint(
            args.checkpoint,
            args.overrides,
            args.split,
            args.out,
            args.limit,
            args.gt_as_pred,
            args.device,
            args.precision,
            args.memory,
        )
    else:  # the protocol self-check on the ground truth needs no model (any other use is refused)
        m = evaluate(None, config_from_args(args), args.split, args.out, args.gt_as_pred, args.limit)
    print(Path(args.out, "metrics.md").read_text())
    print(f"mIoU {100 * m['miou']:.1f} on {m['samples']} samples; wrote {args.out}/metrics.json")
    return 0

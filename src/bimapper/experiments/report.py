"""An experiment's table (mean +- std over seeds, n shown, the paper's figure beside ours) and bar chart."""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

from bimapper.experiments.records import read_record
from bimapper.experiments.runner import record_path
from bimapper.experiments.spec import Experiment, config_hash
from bimapper.experiments.stats import LEVEL, MACHINE_FLOOR, SEEDS_WHEN_OPEN, paired_verdict

__all__ = ["collect", "report_experiment"]

BANDS = ("0-10m", "10-20m", "20-30m", "30-50m")  # the last only where a record has it (the 100 x 50 m range)


def collect(exp: Experiment, results: Path) -> dict[str, list[dict[str, Any]]]:
    """Per variant, the records of the file's seeds that match the variant's current definition
    (records of an older definition are left out: they are listed by :func:`report_experiment`)."""
    out: dict[str, list[dict[str, Any]]] = {}
    for v in exp.variants:
        rows = []
        for seed in exp.seeds:
            path = record_path(results, exp, v.name, seed)
            if path.is_file():
                record = read_record(path)
                record["_stale"] = record.get("config_hash") != config_hash(exp.config(v, seed))
                rows.append(record)
        out[v.name] = rows
    return out


def _stat(values: list[float], scale: float = 100.0, digits: int = 1) -> str:
    if not values:
        return "-"
    mean = statistics.fmean(values) * scale
    text = f"{mean:.{digits}f}"
    text = text.lstrip("-") if float(text) == 0 else text  # no "-0.0"
    if len(values) == 1:
        return text
    return f"{text} ± {statistics.stdev(values) * scale:.{digits}f}"


def _diffs(rows: list[dict[str, Any]], ref: list[dict[str, Any]]) -> list[float]:
    """mIoU of ``rows`` minus ``ref`` on the seeds both have, in seed order of ``rows``."""
    ref_miou = {r["seed"]: r["metrics"]["miou"] for r in ref}
    return [r["metrics"]["miou"] - ref_miou[r["seed"]] for r in rows if r["seed"] in ref_miou]


def _paired(rows: list[dict[str, Any]], ref: list[dict[str, Any]]) -> str:
    """mIoU of ``rows`` minus ``ref`` on the seeds both have (points, mean ± std) and the number of pairs."""
    diffs = _diffs(rows, ref)
    if not diffs:
        return "-"
    text = _stat(diffs)
    return f"{'' if text.startswith(('-', '0.0')) else '+'}{text} ({len(diffs)})"


def _verdict(rows: list[dict[str, Any]], ref: list[dict[str, Any]]) -> str:
    diffs = _diffs(rows, ref)
    return paired_verdict(diffs).cell() if diffs else "-"


def report_experiment(exp: Experiment, results: str | Path = "results") -> tuple[Path, Path]:
    """Write ``RESULTS/<experiment>/report.md`` and ``report.png``; returns their paths."""
    results = Path(results)
    rows = collect(exp, results)
    fresh = {name: [r for r in recs if not r["_stale"]] for name, recs in rows.items()}
    any_record = next((r for recs in fresh.values() for r in recs), None)
    classes = any_record["metrics"]["classes"] if any_record else []
    scored = [i for i, c in enumerate(classes) if c != "background"]
    with_cd = bool(any_record and "cd" in any_record["metrics"])
    has_paper = any(v.paper for v in exp.variants)
    ref = exp.reference
    refs = {v.name: exp.reference_of(v) for v in exp.variants}
    own = any(v.reference for v in exp.variants)  # rows paired with different variants: name each row's
    label = "vs reference" if own else f"vs {ref}"
    paired = [f"{label} (pairs)", f"{100 * LEVEL:.0f}% t-interval, verdict"] if ref or own else []
    whose = "that of the variant named after it (its reference)" if own else f"{ref}'s"
    head = ["variant", "n", "mIoU"] + paired + (["paper mIoU"] if has_paper else [])
    head += [f"{classes[i]} IoU" for i in scored] + ([f"{classes[i]} CD" for i in scored] if with_cd else [])
    bands = [b for b in BANDS if any(f"miou_{b}" in r["metrics"] for recs in fresh.values() for r in recs)]
    head += [f"mIoU {b}" for b in bands]
    with_ap = any("vector" in r["metrics"] for recs in fresh.values() for r in recs)
    head += ["vector mAP"] if with_ap else []
    lines = [
        f"# {exp.name}",
        "",
        (exp.description + "\n") if exp.description else "",
        f"Base config {', '.join(exp.base)}; evaluated on the `{exp.split}` split; seeds {list(exp.seeds)}. "
        "IoU in %, Chamfer distance in metres; mean ± sample standard deviation over the n seeds recorded.",
        (
            f"`{label}`: the row's mIoU minus {whose} on the same "
            "seed (the same world), mean ± std over the seeds both have (their number in brackets): each seed renders "
            "other towns, so this paired difference is the comparison; the spread of the absolute mIoU also holds how "
            "hard each world is."
        )
        if paired
        else None,
        (
            f"`t-interval, verdict`: the {100 * LEVEL:.0f}% Student-t interval of that mean (sample std, ddof 1, "
            f"n - 1 degrees of freedom) against the machine floor of {100 * MACHINE_FLOOR:.1f} points (one "
            "configuration and seed measured on two machines): ahead / behind when the whole interval is beyond "
            f"the floor, same when it is inside it, open when it touches it ({SEEDS_WHEN_OPEN} seeds are asked "
            'for); docs/RESULTS.md, "How a verdict is read".'
        )
        if paired
        else None,
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for v in exp.variants:
        recs = [r["metrics"] for r in fresh[v.name]]
        cells = [v.name, str(len(recs)), _stat([m["miou"] for m in recs])]
        if paired:
            r = refs[v.name]
            if r is None:
                cells += ["reference" if v.name in refs.values() else "-", "-"]
            else:
                cell = _paired(fresh[v.name], fresh[r])
                cells.append(f"{cell} vs {r}" if own and cell != "-" else cell)
                cells.append(_verdict(fresh[v.name], fresh[r]))
        if has_paper:
            cells.append(f"{v.paper['miou']:.1f}" if "miou" in v.paper else "-")
        cells += [_stat([m["iou"][i] for m in recs]) for i in scored]
        if with_cd:
            cells += [_stat([m["cd"][i] for m in recs], 1.0, 3) for i in scored]
        cells += [_stat([m[f"miou_{b}"] for m in recs if f"miou_{b}" in m]) for b in bands]
        if with_ap:  # MapTR's vector AP of the vectoriser's polylines (records since 2026-12-20)
            cells.append(_stat([m["vector"]["map"] for m in recs if m.get("vector", {}).get("map") is not None]))
        lines.append("| " + " | ".join(cells) + " |")
    lines += _vector_table(exp, fresh)
    if exp.robustness:
        lines += _robustness_table(exp, fresh)
    stale = [f"{name} seed {r['seed']}" for name, recs in rows.items() for r in recs if r["_stale"]]
    if stale:
        lines += ["", f"Left out, recorded under an older definition of the variant: {', '.join(stale)}."]
    dirty = [f"{name} seed {r['seed']}" for name, recs in fresh.items() for r in recs if r.get("git_dirty")]
    if dirty:
        lines += [
            "",
            f"Recorded with uncommitted changes in the checkout (`git_dirty`): {', '.join(dirty)}. Before 7bb466f the "
            "flag also counted edits to results/ and docs/ (a report rewritten while a run trained), so on older "
            "records it does not by itself mean the code differed from the named commit.",
        ]
    machines = sorted({_machine(r) for recs in fresh.values() for r in recs})
    if machines:
        lines += ["", "Machines: " + "; ".join(machines) + "."]
    commits = sorted({str(r.get("git_commit"))[:10] for recs in fresh.values() for r in recs})
    lines += [
        "",
        f"Records: `{results / exp.name}/<variant>/seed<k>.json` (code {', '.join(commits) or '-'}); "
        f"regenerate with `bimapper experiment run {exp.path}`, then `bimapper experiment report {exp.path}`.",
    ]
    folder = results / exp.name
    folder.mkdir(parents=True, exist_ok=True)
    md = folder / "report.md"
    md.write_text("\n".join(line for line in lines if line is not None) + "\n")
    png = _bar_chart(exp, fresh, folder / "report.png")
    return md, png


def _machine(record: dict[str, Any]) -> str:
    """One machine as the report names it: CPU, cores, host fingerprint (records before it: not recorded)."""
    m = record.get("machine")
    if not m:
        return "not recorded (records before 2026-12-18)"
    host = f", host {m['host']}" if m.get("host") else ""
    return f"{m.get('cpu')} x {m.get('cores')}{host}, torch {m.get('torch')}"


def _map_at(vector: dict[str, Any], threshold: float) -> float | None:
    """MapTR's mAP at one Chamfer threshold: the mean AP over the classes that have one there."""
    aps = [by_t.get(f"{threshold:g}") for by_t in vector.get("ap", {}).values()]
    aps = [a for a in aps if a is not None]
    return sum(aps) / len(aps) if aps else None


def _vector_table(exp: Experiment, fresh: dict[str, list[dict[str, Any]]]) -> list[str]:
    """Per variant: which path made the polylines, MapTR's AP per class and mAP, and HDMapNet's own mAP
    (records carrying ``vector.hdmapnet``, since issue 37's heads); mean ± std over seeds, in %."""
    vec = {
        n: [r["metrics"]["vector"] for r in recs if "hdmapnet" in r["metrics"].get("vector", {})]
        for n, recs in fresh.items()
    }
    if not any(vec.values()):
        return []
    names = next(list(v[0]["ap_class"]) for v in vec.values() if v)
    thresholds = next(v[0]["thresholds"] for v in vec.values() if v)
    lines = [
        "",
        f"Vector maps: MapTR's AP (Chamfer thresholds {' / '.join(f'{t:g}' for t in thresholds)} m) per class and "
        "mAP, and HDMapNet's own mAP (its definition; not comparable with MapTR's), of the polylines from the "
        "vectoriser or from the instance and direction heads (`source`; a heads model's logits also go through "
        "the vectoriser: the last column); in %.",
        "",
        "| variant | n | source | "
        + " | ".join(f"{n} AP" for n in names)
        + " | mAP | "
        + " | ".join(f"mAP@{t:g} m" for t in thresholds)
        + " | HDMapNet mAP | vectoriser mAP, same checkpoint |",
        "|" + "---|" * (6 + len(names) + len(thresholds)),
    ]
    for name, vs in vec.items():
        if not vs:
            continue
        cells = [name, str(len(vs)), "/".join(sorted({v["source"] for v in vs}))]
        cells += [_stat([v["ap_class"][n] for v in vs if v["ap_class"].get(n) is not None]) for n in names]
        cells.append(_stat([v["map"] for v in vs if v.get("map") is not None]))
        cells += [_stat([m for v in vs if (m := _map_at(v, t)) is not None]) for t in thresholds]
        cells.append(_stat([v["hdmapnet"]["map"] for v in vs if v["hdmapnet"].get("map") is not None]))
        cells.append(_stat([v["vectoriser"]["map"] for v in vs if v.get("vectoriser", {}).get("map") is not None]))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _robustness_table(exp: Experiment, fresh: dict[str, list[dict[str, Any]]]) -> list[str]:
    """Per variant: the nominal mIoU on the benchmark's samples, the mean drop over the held-out rigs,
    each rig's drop and (with the corruption suite) mRR; mean ± std over seeds, points of mIoU."""
    summaries = {name: [r["robustness"] for r in recs if "robustness" in r] for name, recs in fresh.items()}
    first = next((s for ss in summaries.values() for s in ss), None)
    if first is None:
        return []
    rigs = [r["rig"] for r in first.get("rigs", [])]
    head = ["variant", "n", "nominal mIoU"] + (["mean rig drop"] + rigs if rigs else [])
    head += ["mRR"] if "mRR" in first else []
    corr = list(dict.fromkeys(r["corruption"] for r in first.get("corruptions", [])))
    head += [f"{c} drop" for c in corr]
    lines = [
        "",
        f"## Robustness ({', '.join(exp.robustness.suites)}; first {exp.robustness.limit} samples of `{exp.split}`)",
        "",
        "mIoU on the nominal rig, and the paired drop (points) on each held-out rig the model never saw, "
        "the correct calibration given (docs/ROBUSTNESS.md defines the rigs), and per corruption the mean drop "
        "over its three severities; mean ± std over the n seeds.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for v in exp.variants:
        ss = summaries[v.name]
        cells = [v.name, str(len(ss)), _stat([s["nominal"]["miou"] for s in ss])]
        if rigs:
            cells.append(_stat([s["mean_rig_drop"] for s in ss if "mean_rig_drop" in s]))
            drops = [{r["rig"]: r["drop"] for r in s.get("rigs", [])} for s in ss]
            cells += [_stat([d[rig] for d in drops if rig in d]) for rig in rigs]
        if "mRR" in first:
            cells.append(_stat([s["mRR"] for s in ss if "mRR" in s]))
        for c in corr:  # the mean drop over the three severities, per seed
            per_seed = [[r["drop"] for r in s.get("corruptions", []) if r["corruption"] == c] for s in ss]
            cells.append(_stat([statistics.fmean(d) for d in per_seed if d]))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _bar_chart(exp: Experiment, fresh: dict[str, list[dict[str, Any]]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [v.name for v in exp.variants]
    means = [100 * statistics.fmean([r["metrics"]["miou"] for r in fresh[n]]) if fresh[n] else 0.0 for n in names]
    stds = [
        100 * statistics.stdev([r["metrics"]["miou"] for r in fresh[n]]) if len(fresh[n]) > 1 else 0.0 for n in names
    ]
    fig, ax = plt.subplots(figsize=(max(4.0, 0.9 * len(names) + 1.5), 3.2), dpi=120)
    xs = range(len(names))
    ax.bar(xs, means, yerr=stds, capsize=4, color="#4c72b0", label="ours (mean ± std over seeds)")
    papers = [(i, v.paper["miou"]) for i, v in enumerate(exp.variants) if "miou" in v.paper]
    if papers:
        ax.scatter([i for i, _ in papers], [p for _, p in papers], marker="D", color="#dd8452", zorder=3, label="paper")
    for i, n in enumerate(names):
        ax.annotate(f"n={len(fresh[n])}", (i, 0), xytext=(0, 2), textcoords="offset points", ha="center", fontsize=7)
    ax.set_xticks(list(xs), names, rotation=30, ha="right")
    ax.set_ylabel("mIoU (%)")
    ax.set_title(f"{exp.name} ({exp.split} split)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path

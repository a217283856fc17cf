"""Experiment files: a base config, named variants (configs layered over it + ``--set`` overrides),
seeds, and the paper's figures to print beside ours (docs/experiments.md).

    name: table3                       # default: the file name
    base: synthetic-demo               # a config name or path, or a list of them (layered)
    seeds: [0, 1, 2]
    split: val                         # the split each run is evaluated on (held-out towns)
    variants:
      - name: baseline
        set: [model.asl.enabled=false, model.aml.mode=off]
        paper: {miou: 36.4}            # optional: the paper's figures for this row
      - name: lss
        config: [models/lss]           # optional: configs layered over the base
    robustness: {suites: [rigs], limit: 40}   # optional: `bimapper robustness` on every finished run
    reference: baseline                # optional: the report adds each row's paired mIoU difference to it
                                       # (a variant's own `reference: lss` pairs that row with another one)
    require: [vector.hdmapnet]         # optional: metrics (dotted keys) a record of another experiment must
                                       # carry to be copied; without them the run is evaluated (trained) again
    # a variant's `budget: 4` trains on 4x the samples (bimapper.config.budget: scenes, samples per epoch)
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from bimapper.config import Config, config_to_yaml, load_config, with_overrides
from bimapper.config.budget import with_budget
from bimapper.config.io import VARIANT_REFERENCE, read_yaml_file, variant_reference
from bimapper.errors import ConfigError
from bimapper.files import check_keys, check_name, short

__all__ = ["Experiment", "RobustnessPlan", "Variant", "config_hash", "load_experiment"]

_TOP_KEYS = {"name", "base", "seeds", "split", "variants", "description", "robustness", "reference", "require"}
_ROBUSTNESS_KEYS = {"suites", "limit", "corruptions"}
_VARIANT_KEYS = {"name", "config", "set", "paper", "description", "reference", "budget"}


@dataclass(frozen=True)
class Variant:
    """One row: configs layered over the experiment's base, then dotted overrides."""

    name: str
    configs: tuple[str, ...] = ()
    overrides: tuple[str, ...] = ()
    paper: dict[str, float] = field(default_factory=dict)
    description: str = ""
    reference: str | None = None  # another variant this row is paired with (default: the experiment's)
    budget: float = 1.0  # the training-budget factor (bimapper.config.budget), applied after the overrides


@dataclass(frozen=True)
class RobustnessPlan:
    """The robustness suites run on each finished run's checkpoint (first ``limit`` samples of the
    experiment's split); their summary goes into the run's record."""

    suites: tuple[str, ...] = ("rigs",)
    limit: int = 40
    corruptions: tuple[str, ...] | None = None  # the corruption suite's subset; None = all

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"suites": list(self.suites), "limit": self.limit}
        if self.corruptions is not None:  # absent when all: records before the subset read the same
            out["corruptions"] = list(self.corruptions)
        return out


@dataclass(frozen=True)
class Experiment:
    name: str
    base: tuple[str, ...]
    seeds: tuple[int, ...]
    variants: tuple[Variant, ...]
    split: str = "val"
    path: Path = Path("experiment.yaml")  # the file; configs named relative to its folder resolve there
    description: str = ""
    robustness: RobustnessPlan | None = None
    reference: str | None = None  # a variant: the report shows each row minus it, seed by seed
    require: tuple[str, ...] = ()  # dotted metric keys a shared record must carry (records older than a metric)

    @property
    def folder(self) -> Path:
        return self.path.parent

    def reference_of(self, variant: Variant) -> str | None:
        """The variant ``variant``'s row is paired with in the report (``None``: none, or itself)."""
        ref = variant.reference or self.reference
        return None if ref == variant.name else ref

    def variant(self, name: str) -> Variant:
        for v in self.variants:
            if v.name == name:
                return v
        raise ConfigError(f"experiment {self.name}: no variant '{name}'; variants: {[v.name for v in self.variants]}")

    def config(self, variant: Variant, seed: int, _via: tuple[str, ...] = ()) -> Config:
        """The resolved config of ``variant`` at ``seed`` (validated). A ``train.init_from`` of
        ``variant:NAME`` becomes ``variant:NAME@HASH``, HASH the named variant's config hash, so that the
        run's identity changes with the run it starts from."""
        names = [self._resolve(n) for n in (*self.base, *variant.configs)]
        try:
            cfg = with_budget(with_overrides(load_config(names), [*variant.overrides, f"seed={seed}"]), variant.budget)
        except ConfigError as exc:
            raise ConfigError(f"experiment {self.name}, variant {variant.name}: {exc}") from None
        ref, name = cfg.train.init_from, variant_reference(cfg.train.init_from)
        if name is None:
            return cfg
        where = f"experiment {self.name}, variant {variant.name}: train.init_from"
        if name == variant.name or name in _via or "@" in name:
            raise ConfigError(f"{where}: {ref!r} must name another variant, without a cycle or '@'")
        if name not in [v.name for v in self.variants]:
            raise ConfigError(f"{where}: no variant {name!r}; variants: {[v.name for v in self.variants]}")
        start = config_hash(self.config(self.variant(name), seed, (*_via, variant.name)))
        return with_overrides(cfg, [f"train.init_from={VARIANT_REFERENCE}{name}@{start}"])

    def _resolve(self, name: str) -> str:
        local = self.folder / name
        return str(local) if local.is_file() else name


def _changed(data: Any, default: Any) -> Any:
    """The parts of a nested mapping that differ from ``default`` (``None``: nothing differs)."""
    if isinstance(data, dict) and isinstance(default, dict):
        out = {k: d for k, v in data.items() if (d := _changed(v, default.get(k, _MISSING))) is not None}
        return out or None
    return None if data == default else data


_MISSING = object()


def config_hash(cfg: Config) -> str:
    """A short hash of the resolved config without its seed and name (the run's identity per seed).

    Only the values that differ from the schema's defaults enter it, so a config key added later with a
    default that keeps the old behaviour leaves every earlier record valid (docs/experiments.md); the
    code itself is identified by the record's git commit, not by this hash."""
    data = _changed(yaml.safe_load(config_to_yaml(cfg)), yaml.safe_load(config_to_yaml(Config()))) or {}
    data.pop("seed", None), data.pop("name", None)
    return hashlib.sha256(yaml.safe_dump(data, sort_keys=True).encode()).hexdigest()[:16]


def _strings(value: Any, where: str) -> tuple[str, ...]:
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not all(isinstance(v, str) for v in items):
        raise ConfigError(f"{where}: expected a string or a list of strings, got {value!r}")
    return tuple(items)


def _budget(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 100:
        raise ConfigError(f"{where}: expected a training-budget factor in (0, 100], got {value!r}")
    return float(value)


def _robustness(value: Any, where: str) -> RobustnessPlan | None:
    from bimapper.robustness import SUITES

    if value is None:
        return None
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a mapping with suites and limit, got {value!r}")
    check_keys(value, _ROBUSTNESS_KEYS, where, ConfigError)
    default = RobustnessPlan()
    suites = _strings(value.get("suites", list(default.suites)), f"{where}.suites")
    bad = sorted(set(suites) - set(SUITES))
    if bad or not suites:
        raise ConfigError(f"{where}.suites: expected some of {list(SUITES)}, got {list(suites)}")
    limit = value.get("limit", default.limit)
    if not isinstance(limit, int) or isinstance(limit, bool) or limit < 1:
        raise ConfigError(f"{where}.limit: expected a number of samples >= 1, got {limit!r}")
    corruptions = None
    if "corruptions" in value:
        from bimapper.robustness import CORRUPTIONS

        corruptions = _strings(value["corruptions"], f"{where}.corruptions")
        bad = sorted(set(corruptions) - set(CORRUPTIONS))
        if bad or not corruptions or "corruptions" not in suites:
            raise ConfigError(
                f"{where}.corruptions: a subset of {list(CORRUPTIONS)} for the 'corruptions' suite, "
                f"got {list(corruptions)}"
            )
        corruptions = tuple(dict.fromkeys(corruptions))
    return RobustnessPlan(tuple(dict.fromkeys(suites)), limit, corruptions)


def load_experiment(path: str | Path) -> Experiment:
    """Read and check an experiment file; errors name the file and the key."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"experiment file {path} does not exist")
    data = read_yaml_file(path, "experiment file")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping with base, seeds and variants")
    check_keys(data, _TOP_KEYS, str(path), ConfigError, required=("base", "variants"))
    seeds = data.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise ConfigError(f"{path}.seeds: expected a non-empty list of seeds >= 0, got {seeds!r}")
    variants = []
    for i, v in enumerate(data["variants"] or []):
        where = f"{path}.variants[{i}]"
        if not isinstance(v, dict) or not isinstance(v.get("name"), str) or not v["name"]:
            raise ConfigError(f"{where}: each variant needs a name")
        check_keys(v, _VARIANT_KEYS, f"{where} ({v['name']})", ConfigError)
        if not all(c.isalnum() or c in "-_." for c in v["name"]) or ".." in v["name"]:
            raise ConfigError(
                f"{where}.name: letters, digits and -_. only, no '..' (it names a folder), got {short(v['name'])}"
            )
        paper = v.get("paper", {}) or {}
        if not isinstance(paper, dict) or not all(isinstance(x, (int, float)) for x in paper.values()):
            raise ConfigError(f"{where}.paper: expected a mapping of metric -> number, got {paper!r}")
        variants.append(
            Variant(
                v["name"],
                _strings(v.get("config", []), f"{where}.config"),
                _strings(v.get("set", []), f"{where}.set"),
                {k: float(x) for k, x in paper.items()},
                str(v.get("description", "")),
                v.get("reference"),
                _budget(v.get("budget", 1.0), f"{where}.budget"),
            )
        )
    names = [v.name for v in variants]
    if not variants or len(set(names)) != len(names):
        raise ConfigError(f"{path}.variants: expected a non-empty list of distinctly named variants, got {names}")
    exp = Experiment(
        check_name(str(data.get("name", path.stem)), f"{path}.name (it names the results folder)", ConfigError),
        _strings(data["base"], f"{path}.base"),
        tuple(seeds),
        tuple(variants),
        str(data.get("split", "val")),
        path,
        str(data.get("description", "")),
        _robustness(data.get("robustness"), f"{path}.robustness"),
        data.get("reference"),
        _strings(data.get("require", []), f"{path}.require"),
    )
    if exp.reference is not None and exp.reference not in names:
        raise ConfigError(f"{path}.reference: expected one of the variants {names}, got {exp.reference!r}")
    for i, v in enumerate(exp.variants):
        if v.reference is not None and (v.reference not in names or v.reference == v.name):
            others = [n for n in names if n != v.name]
            where = f"{path}.variants[{i}].reference ({v.name})"
            raise ConfigError(f"{where}: expected one of {others}, got {v.reference!r}")
    for v in exp.variants:  # every variant must resolve before anything runs
        exp.config(v, exp.seeds[0])
    return exp

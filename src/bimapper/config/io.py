"""Loading, overriding and saving configs.

A config file is YAML; the shipped ones are package data (``bimapper/configs/*.yaml``, read with
``importlib.resources``, so they resolve from an installed wheel in any folder). A file may name
``base:`` files whose values it overrides: each is a path relative to the file, else a shipped
config by name (``tiny-cpu`` or ``tiny-cpu.yaml``; ``preset:tiny-cpu`` is the same).

Several configs can be layered (``load_config(["nuscenes-paper", "models/lss"])``, on the command
line ``--config nuscenes-paper --config models/lss``): each overrides the ones before it. The shipped
``models/<row>`` configs hold only a ``model:`` section (one row of the paper's tables), so every
row runs on every dataset config.

Command-line overrides are dotted ``key=value`` pairs whose value is read as YAML
(``model.fusion.lv_weight=0.1``, ``grid.xbound=[-30,30,0.3]``). The result is validated into
:class:`~bimapper.config.schema.Config`: unknown keys and wrong types are errors naming the dotted key.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterable, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from bimapper.config.schema import Config
from bimapper.config.typed import from_data, to_data
from bimapper.errors import BimapperError, ConfigError
from bimapper.files import read_limited, short
from bimapper.rigs import bundled_rigs

__all__ = [
    "PATH_KEYS",
    "VARIANT_REFERENCE",
    "variant_reference",
    "with_absolute_paths",
    "with_overrides",
    "load_config",
    "config_from_dict",
    "parse_override",
    "apply_overrides",
    "save_config",
    "config_to_yaml",
    "resolve_config_path",
    "shipped_config_names",
    "shipped_configs",
    "RESOLVED_CONFIG_NAME",
    "MAX_YAML_VALUES",
    "read_yaml_file",
]

RESOLVED_CONFIG_NAME = "config.yaml"
"""File name of the resolved config that every run writes into its output folder."""


class _Loader(yaml.SafeLoader):
    """YAML 1.2 booleans: only true/false. (YAML 1.1 reads `off`, `on`, `yes`, `no` as booleans,
    which would turn `model.aml.mode: off` into False.) YAML 1.2 floats too: `1e-4` is a number
    (YAML 1.1 wants a dot, `1.0e-4`, and reads `1e-4` as a string)."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:bool"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789")
)


MAX_YAML_VALUES = 100_000
"""Most values a config or experiment YAML may expand to, aliases counted at every use (the shipped
configs have a few hundred): a nested-alias file of a few hundred bytes can expand to billions."""


def _expanded_size(node: yaml.Node, where: str) -> int:
    """Number of values ``node`` stands for with every alias expanded; refuses recursive aliases and
    stops counting past :data:`MAX_YAML_VALUES`."""
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(n: yaml.Node) -> int:
        key = id(n)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise ConfigError(f"{where}: a YAML alias refers to itself (a recursive value); refused")
        active.add(key)
        total = 1
        if isinstance(n, yaml.SequenceNode):
            children = n.value
        elif isinstance(n, yaml.MappingNode):
            children = [c for pair in n.value for c in pair]
        else:
            children = []
        for child in children:
            total += size(child)
            if total > MAX_YAML_VALUES:
                break
        active.discard(key)
        sizes[key] = total
        return total

    return size(node)


def _load_yaml(text: str, where: str = "YAML") -> Any:
    """``text`` parsed with the YAML 1.2 rules of :class:`_Loader`, refusing a document that expands
    to more than :data:`MAX_YAML_VALUES` values."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if _expanded_size(node, where) > MAX_YAML_VALUES:
            raise ConfigError(
                f"{where}: expands to more than {MAX_YAML_VALUES} values (nested aliases?); a config is far smaller"
            )
        return loader.construct_document(node)
    finally:
        loader.dispose()


def read_yaml_file(path: Path, what: str = "config file") -> Any:
    """A YAML file of at most :data:`~bimapper.files.MAX_INPUT_BYTES` (refused before parsing when
    larger), parsed as :func:`_load_yaml` does; errors name the file."""
    try:
        text = read_limited(path, what)
    except BimapperError as exc:
        raise ConfigError(str(exc)) from None
    try:
        return _load_yaml(text, str(path))
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({short(str(exc), 400)})") from None


_PRESET = "preset:"  # older spelling of "a shipped config by name"


def shipped_configs() -> Path:
    """The folder of the shipped configs inside the installed package."""
    return Path(str(resources.files("bimapper") / "configs"))


def shipped_config_names() -> list[str]:
    """Names of the shipped configs (``--config NAME``; ``models/<row>`` for the model overlays)."""
    root = shipped_configs()
    return sorted(p.relative_to(root).with_suffix("").as_posix() for p in root.rglob("*.yaml"))


def _shipped(name: str) -> Path | None:
    name = name[len(_PRESET) :] if name.startswith(_PRESET) else name
    rel = Path(name if name.endswith(".yaml") else f"{name}.yaml")
    if rel.is_absolute() or ".." in rel.parts:
        return None
    path = shipped_configs() / rel
    return path if path.is_file() else None


def resolve_config_path(name_or_path: str | Path) -> Path:
    """A config file path, or a name: ``configs/<name>.yaml`` in the current folder (a user's own
    configs), then the shipped config ``<name>``."""
    text = str(name_or_path)
    path = Path(name_or_path)
    if not text.startswith(_PRESET):
        if path.is_file():
            return path
        candidate = Path.cwd() / "configs" / f"{text}.yaml"
        if candidate.is_file():
            return candidate
    shipped = _shipped(text)
    if shipped is not None:
        return shipped
    raise ConfigError(
        f"config '{name_or_path}': no such file, configs/<name>.yaml or shipped config; "
        f"shipped: {', '.join(shipped_config_names())}"
    )


def _read_yaml(path: Path, chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    path = path.resolve()
    if path in chain:
        raise ConfigError(f"{path}: 'base' chain loops back to itself")
    data = read_yaml_file(path) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    base = data.pop("base", None)
    if base is None:
        return data
    bases = base if isinstance(base, list) else [base]
    merged: dict[str, Any] = {}
    for b in bases:  # later bases override earlier ones, the file overrides them all
        if not isinstance(b, str):
            raise ConfigError(
                f"{path}: 'base' must be a file name, a shipped config name or a list of them, got {base!r}"
            )
        merged = _merge(merged, _read_yaml(_base_path(path, b), (*chain, path)))
    return _merge(merged, data)


def _base_path(path: Path, base: str) -> Path:
    """A ``base:`` entry of ``path``: relative to its folder, else a shipped config."""
    local = path.parent / base
    if not base.startswith(_PRESET) and local.is_file():
        return local
    shipped = _shipped(base)
    if shipped is None:
        raise ConfigError(
            f"{path}: base '{base}' is neither a file next to it nor a shipped config "
            f"({', '.join(shipped_config_names())})"
        )
    return shipped


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


MAX_OVERRIDE_CHARS = 10_000
"""Longest ``--set key=value`` accepted."""


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"a.b.c=value"`` -> (``["a", "b", "c"]``, YAML-parsed value)."""
    key, sep, raw = text.partition("=")
    parts = key.strip().split(".")
    if not sep or not all(parts):
        raise ConfigError(f"override {short(text)}: expected dotted.key=value")
    if len(text) > MAX_OVERRIDE_CHARS:
        raise ConfigError(f"override {short(text)}: {len(text)} characters, at most {MAX_OVERRIDE_CHARS}")
    try:
        value = _load_yaml(raw, f"override '{key.strip()}'") if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ConfigError(f"override {short(text)}: value is not valid YAML ({short(str(exc), 300)})") from None
    return parts, value


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Apply dotted overrides to plain config data (a new dict; the input is not changed)."""
    out = copy.deepcopy(data)
    for text in overrides:
        parts, value = parse_override(text)
        node = out
        for i, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"override {short(text)}: '{'.'.join(parts[: i + 1])}' is a value, not a section")
            node = child
        node[parts[-1]] = value
    return out


def config_from_dict(data: dict[str, Any], overrides: Iterable[str] = ()) -> Config:
    """Validate plain data (plus overrides) into a :class:`Config`.

    The data is laid over the defaults first, so an override can only name keys the schema has.
    """
    return from_data(Config, apply_overrides(_merge(to_data(Config()), data), overrides))


def with_overrides(config: Config, overrides: Iterable[str]) -> Config:
    """``config`` with dotted overrides applied, validated again."""
    return config_from_dict(to_data(config), overrides)


def load_config(name_or_path: str | Path | Sequence[str | Path] | None = None, overrides: Iterable[str] = ()) -> Config:
    """Load a config file (or the defaults when None; several files: each overrides the ones before
    it), apply overrides, validate."""
    names = [] if name_or_path is None else [name_or_path] if isinstance(name_or_path, (str, Path)) else name_or_path
    data: dict[str, Any] = {}
    for name in names:
        data = _merge(data, _read_yaml(resolve_config_path(name)))
    return config_from_dict(data, overrides)


PATH_KEYS = ("data.root", "data.synthetic.cache", "gt.cache", "model.encoder.weights_path", "train.init_from")
"""Config keys that name files or folders (``data.rig`` too, when it is a file rather than a bundled rig;
``train.init_from`` unless it names an experiment variant, ``variant:NAME``)."""

VARIANT_REFERENCE = "variant:"
"""How ``train.init_from`` names another variant's run of the same experiment and seed."""


def variant_reference(value: str | None) -> str | None:
    """What follows ``variant:`` in a ``train.init_from`` that names an experiment variant (``NAME`` or,
    resolved, ``NAME@HASH``); None for a file or no value."""
    if value is None or not str(value).startswith(VARIANT_REFERENCE):
        return None
    return str(value)[len(VARIANT_REFERENCE) :]


def with_absolute_paths(config: Config, base: str | Path | None = None) -> Config:
    """``config`` with every relative path of :data:`PATH_KEYS` (and a rig file) made absolute against
    ``base`` (default: the current folder). A run stores its config so, so that a checkpoint read from
    another folder reads and writes the same files."""
    base = Path(base) if base is not None else Path.cwd()
    data = to_data(config)

    def absolute(value: str) -> str:
        return str(value) if Path(value).is_absolute() else str((base / value).resolve())

    for key in PATH_KEYS:
        *parents, leaf = key.split(".")
        section = data
        for part in parents:
            section = section[part]
        if section[leaf] is not None and variant_reference(section[leaf]) is None:
            section[leaf] = absolute(section[leaf])
    rig = data["data"]["rig"]
    if rig not in bundled_rigs() and (base / rig).is_file():
        data["data"]["rig"] = absolute(rig)
    return config_from_dict(data)


def config_to_yaml(config: Config) -> str:
    """The resolved config as YAML text (loading it back gives an equal config)."""
    return yaml.safe_dump(to_data(config), sort_keys=False, default_flow_style=None)


def save_config(config: Config, folder: str | Path) -> Path:
    """Write the resolved config as ``folder/config.yaml`` (every run does this); returns the path."""
    path = Path(folder) / RESOLVED_CONFIG_NAME
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(config_to_yaml(config))
    return path

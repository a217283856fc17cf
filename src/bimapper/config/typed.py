"""Plain data <-> typed dataclass trees, with errors that name the dotted key.

Supported field types: bool, int, float (ints accepted), str, ``Literal[...]``, ``X | None``,
``tuple[T, ...]``, fixed ``tuple[A, B]``, ``list[T]``, ``dict[str, T]`` and nested dataclasses.
A dataclass may define ``validate(self, key: str)`` for checks across fields; it runs after
its fields are converted.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, Literal, TypeVar, Union

from bimapper.errors import ConfigError
from bimapper.files import short

__all__ = ["from_data", "to_data"]

T = TypeVar("T")


def _describe(tp: Any) -> str:
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return f"a list of {_describe(args[0])}"
    if origin is tuple:
        return f"a list of {len(args)} values ({', '.join(_describe(a) for a in args)})"
    if origin is list:
        return f"a list of {_describe(args[0])}"
    if origin is dict:
        return f"a mapping of str to {_describe(args[1])}"
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _join(key: str, name: str | int) -> str:
    if isinstance(name, int):
        return f"{key}[{name}]"
    return f"{key}.{name}" if key else name


def _fail(key: str, tp: Any, value: Any) -> ConfigError:
    return ConfigError(f"{key or '<root>'}: expected {_describe(tp)}, got {short(value)} ({type(value).__name__})")


def from_data(tp: type[T], value: Any, key: str = "") -> T:
    """Convert plain data (YAML-loaded) to the type ``tp``; ``ConfigError`` names ``key`` on failure."""
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp):
        return _dataclass(tp, value, key)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None  # type: ignore[return-value]
        options = [a for a in args if a is not type(None)]
        errors = []
        for option in options:
            try:
                return from_data(option, value, key)
            except ConfigError as exc:
                errors.append(str(exc))
        if len(options) == 1:
            raise ConfigError(errors[0]) from None
        raise _fail(key, tp, value)
    if origin is Literal:
        if value in args and type(value) in {type(a) for a in args}:
            return value
        raise _fail(key, tp, value)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise _fail(key, tp, value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(from_data(args[0], v, _join(key, i)) for i, v in enumerate(value))  # type: ignore[return-value]
        if len(value) != len(args):
            raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}: {short(value)}")
        return tuple(from_data(a, v, _join(key, i)) for i, (a, v) in enumerate(zip(args, value, strict=True)))  # type: ignore[return-value]
    if origin is list:
        if not isinstance(value, (list, tuple)):
            raise _fail(key, tp, value)
        return [from_data(args[0], v, _join(key, i)) for i, v in enumerate(value)]  # type: ignore[return-value]
    if origin is dict:
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise _fail(key, tp, value)
        return {k: from_data(args[1], v, _join(key, k)) for k, v in value.items()}  # type: ignore[return-value]
    if tp is bool:
        if isinstance(value, bool):
            return value  # type: ignore[return-value]
        raise _fail(key, tp, value)
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value  # type: ignore[return-value]
        raise _fail(key, tp, value)
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)  # type: ignore[return-value]
        raise _fail(key, tp, value)
    if tp is str:
        if isinstance(value, str):
            return value  # type: ignore[return-value]
        raise _fail(key, tp, value)
    raise TypeError(f"{key}: unsupported config field type {tp!r}")


def _dataclass(tp: type[T], value: Any, key: str) -> T:
    if dataclasses.is_dataclass(value) and type(value) is tp:
        value = to_data(value)
    if not isinstance(value, dict):
        raise _fail(key, tp, value)
    hints = typing.get_type_hints(tp)
    fields = {f.name: f for f in dataclasses.fields(tp) if f.init}
    unknown = [k for k in value if k not in fields]
    if unknown:
        raise ConfigError(
            f"{_join(key, unknown[0])}: unknown key; {'keys' if key else 'top-level keys'} here: {', '.join(fields)}"
        )
    kwargs = {}
    for name, f in fields.items():
        if name in value:
            kwargs[name] = from_data(hints[name], value[name], _join(key, name))
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{_join(key, name)}: required key is missing")
    obj = tp(**kwargs)
    check = getattr(obj, "validate", None)
    if callable(check):
        check(key)
    return obj


def to_data(obj: Any) -> Any:
    """Typed tree -> plain YAML-safe data (tuples become lists)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_data(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    if isinstance(obj, (list, tuple)):
        return [to_data(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_data(v) for k, v in obj.items()}
    return obj

"""Names that become paths, files read with a size bound, writes that fail cleanly.

* :func:`check_name`: a name that becomes one path component (camera, rig, map, experiment, variant,
  slot) is checked once where it enters: no ``/``, ``\\``, ``..``, control characters, not empty.
* :func:`inside`: every writer that joins such a name onto its folder resolves the target and
  refuses one outside the folder (a second line of defence for names that did not pass the check).
* :func:`read_limited` / :func:`read_json`: input files read with a size bound and errors naming
  the file (no bare ``JSONDecodeError``).
* :func:`write_error`: an ``OSError`` of a write (a full disk above all) as one line naming the
  folder and its free space.
"""

from __future__ import annotations

import errno
import json
import os
import reprlib
import shutil
from pathlib import Path
from typing import Any

from bimapper.errors import BimapperError, DatasetError

__all__ = [
    "MAX_INPUT_BYTES",
    "check_keys",
    "check_name",
    "inside",
    "process_alive",
    "read_json",
    "read_limited",
    "short",
    "write_error",
    "write_text_atomic",
]

MAX_INPUT_BYTES = 1 << 20
"""Largest config, experiment, rig or slot-map file read (1 MiB; the shipped ones are a few KiB)."""

_short = reprlib.Repr()
_short.maxstring, _short.maxother, _short.maxlist, _short.maxtuple, _short.maxdict = 60, 60, 8, 8, 6
_short.maxlevel = 3


def short(value: Any, limit: int = 160) -> str:
    """``repr(value)`` cut to at most ``limit`` characters (nested containers elided), for messages
    that quote a value: a huge or deeply shared value never becomes a huge message."""
    text = _short.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_keys(
    data: dict,
    allowed: set[str],
    where: str,
    error: type[BimapperError] = BimapperError,
    required: tuple[str, ...] = (),
    noun: str = "key",
) -> None:
    """``error`` naming ``where`` if the mapping ``data`` has a key outside ``allowed`` (listing both) or
    lacks one of ``required`` (the first missing)."""
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise error(f"{where}: unknown {noun}(s) {unknown}; allowed: {sorted(allowed)}")
    missing = [k for k in required if k not in data]
    if missing:
        raise error(f"{where}: missing {noun} '{missing[0]}'")


def check_name(name: Any, what: str, error: type[BimapperError] = BimapperError) -> str:
    """``name`` if it is safe as one path component, else ``error`` naming ``what`` and the problem:
    empty, not a string, ``/`` or ``\\`` (a path, absolute or not), ``..``, or control characters."""
    if not isinstance(name, str) or not name:
        raise error(f"{what}: expected a non-empty name, got {short(name)}")
    problem = None
    if "/" in name or "\\" in name:
        problem = "contains a path separator ('/' or '\\')"
    elif ".." in name:
        problem = "contains '..'"
    elif any(ord(c) < 32 or ord(c) == 127 for c in name):
        problem = "contains control characters"
    elif name.strip() != name or name == ".":
        problem = "is '.' or starts or ends with white space"
    if problem:
        raise error(f"{what}: {short(name)} {problem}; it names a file or folder, so it must be a plain name")
    return name


def inside(folder: str | Path, path: str | Path, what: str = "output") -> Path:
    """``path`` (joined onto ``folder`` when relative) if it resolves inside ``folder``, else a
    :class:`BimapperError`: no writer puts a file outside the folder it was given."""
    root = Path(folder).resolve()
    target = (root / path).resolve()
    if target != root and root not in target.parents:
        raise BimapperError(f"{what}: {path} would be written outside {folder} (resolves to {target}); refused")
    return target


def read_limited(path: str | Path, what: str, limit: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of ``path``, refused before reading when larger than ``limit`` bytes."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > limit:
            raise DatasetError(f"{what} {path} is {size} bytes; at most {limit} are read (such files are a few KiB)")
        with path.open("rb") as f:
            data = f.read(limit + 1)
    except FileNotFoundError:
        raise DatasetError(f"{what} {path} does not exist") from None
    except OSError as exc:
        raise DatasetError(f"{what} {path} cannot be read ({exc.strerror})") from None
    if len(data) > limit:
        raise DatasetError(f"{what} {path} is larger than {limit} bytes; refused")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{what} {path}: not UTF-8 text (byte {exc.start})") from None


def read_json(path: str | Path, what: str, advice: str = "", expect: type | None = dict) -> Any:
    """``path`` parsed as JSON; a missing, unreadable, truncated or wrongly shaped file (not an
    ``expect`` at the top level) is a :class:`DatasetError` naming it, with ``advice`` appended."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DatasetError(f"{what} {path} does not exist{advice}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{what} {path} cannot be read ({getattr(exc, 'strerror', None) or exc}){advice}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        state = "is empty" if not text.strip() else f"is not valid JSON (truncated or edited? {exc})"
        raise DatasetError(f"{what} {path} {state}{advice}") from None
    if expect is not None and not isinstance(data, expect):
        raise DatasetError(
            f"{what} {path}: expected a JSON {'object' if expect is dict else expect.__name__} at the top level, "
            f"got {type(data).__name__}{advice}"
        )
    return data


def write_error(exc: OSError, path: str | Path, what: str = "file") -> BimapperError:
    """A one-line error for a failed write of ``path``: on a full disk it names the folder and its
    free space, otherwise the system's reason."""
    folder = Path(path).parent
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        free = f"{shutil.disk_usage(probe).free / 2**20:.1f} MiB free"
    except OSError:
        free = "free space unknown"
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return BimapperError(f"cannot write {what} {path}: no space left on the device of {folder} ({free})")
    return BimapperError(f"cannot write {what} {path}: {exc.strerror or exc} ({folder}: {free})")


def write_text_atomic(path: str | Path, text: str, what: str = "file") -> Path:
    """Write ``text`` to ``path`` through a temp file beside it and a rename (a kill leaves the old
    file or the new one); a failed write removes its temp file and is one :func:`write_error` line."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError as exc:
        raise write_error(exc, path, what) from None
    finally:
        tmp.unlink(missing_ok=True)
    return path


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this machine (another user's live process counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True

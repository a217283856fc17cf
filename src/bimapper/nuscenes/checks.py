"""Start-up checks for a nuScenes dataroot, with messages that say exactly what is wrong and how to fix it.

The devkit itself fails late and tersely (an ``assert`` on the table folder, a ``KeyError`` deep in
a map query, a ``FileNotFoundError`` in a DataLoader worker); these checks run before it is used.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from bimapper.errors import DatasetError
from bimapper.files import check_name, read_json

__all__ = ["MAP_NAMES", "MIN_MAP_VERSION", "DEVKIT_SPLITS", "check_dataroot", "check_map_expansion", "check_split"]

MAP_NAMES = ("singapore-onenorth", "singapore-hollandvillage", "singapore-queenstown", "boston-seaport")
MIN_MAP_VERSION = (1, 3)
DEVKIT_SPLITS = ("train", "val", "test", "mini_train", "mini_val", "train_detect", "train_track")
_DOWNLOAD = "https://www.nuscenes.org/download"
_REDOWNLOAD = f" (extract the table again from the nuScenes archive, {_DOWNLOAD}, or re-run `bimapper export-nuscenes`)"


def check_dataroot(root: str | Path | None, version: str) -> Path:
    """The dataroot as a path, after checking that it and its ``version`` table folder exist."""
    if root is None:
        raise DatasetError("data.root: set the nuScenes dataroot (the folder holding samples/, maps/ and v1.0-*)")
    check_name(version, "data.nuscenes.version (it names the table folder)", DatasetError)
    path = Path(root).expanduser()
    if not path.is_dir():
        raise DatasetError(f"nuScenes dataroot {path} does not exist (data.root)")
    tables = path / version
    if not (tables / "sample.json").is_file():
        found = sorted(p.name for p in path.iterdir() if p.is_dir() and p.name.startswith("v1.0"))
        hint = f"; version folders found: {', '.join(found)} (set data.nuscenes.version)" if found else ""
        raise DatasetError(
            f"nuScenes version folder {tables} is missing or has no sample.json "
            f"(data.nuscenes.version='{version}'){hint}"
        )
    return path


def open_devkit(root: Path, version: str) -> Any:
    """The devkit's ``NuScenes`` of ``root`` / ``version``; a table it cannot parse (truncated, edited)
    is a :class:`DatasetError` naming the file instead of the devkit's bare ``JSONDecodeError``."""
    from nuscenes.nuscenes import NuScenes

    try:
        return NuScenes(version=version, dataroot=str(root), verbose=False)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        for table in sorted((root / version).glob("*.json")):  # the failure path only: find the broken table
            read_json(table, "nuScenes table", _REDOWNLOAD, expect=None)
        raise DatasetError(f"nuScenes {version} in {root}: a table is not valid JSON ({exc}){_REDOWNLOAD}") from None
    except (KeyError, TypeError, AttributeError) as exc:  # valid JSON of the wrong shape
        raise DatasetError(
            f"nuScenes {version} in {root}: a table does not have the devkit's layout ({type(exc).__name__}: "
            f"{str(exc)[:200]}){_REDOWNLOAD}"
        ) from None


def _version_tuple(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(p) for p in str(text).split("."))
    except ValueError:
        return (0,)


def map_version(path: Path) -> str:
    """The ``version`` of a map-expansion JSON ('1.0' when absent, as the devkit assumes)."""
    try:
        with path.open("rb") as fh:
            head = fh.read(1 << 20).decode("utf-8", "ignore")
        match = re.search(r'"version"\s*:\s*"([^"]+)"', head)
        if match:
            return match[1]
        return str(json.loads(path.read_text()).get("version", "1.0"))
    except (OSError, json.JSONDecodeError, AttributeError) as exc:
        raise DatasetError(f"map expansion {path} is not readable JSON ({exc})") from exc


def check_map_expansion(root: Path, map_names: list[str] | tuple[str, ...]) -> None:
    """Each map JSON exists under ``root/maps/expansion/`` and is map-expansion v1.3 or later."""
    expansion = root / "maps" / "expansion"
    for name in map_names:
        if name not in MAP_NAMES:
            raise DatasetError(f"log location '{name}' is not one of the devkit's maps ({', '.join(MAP_NAMES)})")
        path = expansion / f"{name}.json"
        if not path.is_file():
            misplaced = [
                p for p in (root / "maps" / f"{name}.json", root / "expansion" / f"{name}.json") if p.is_file()
            ]
            if misplaced:
                raise DatasetError(
                    f"map expansion {misplaced[0]} is in the wrong folder: the devkit reads {path} "
                    f"(move the map-expansion JSON files into {expansion}/)"
                )
            raise DatasetError(
                f"map expansion {path} is missing: download the nuScenes map expansion (v1.3) from {_DOWNLOAD} "
                f"and unpack its JSON files into {expansion}/"
            )
        version = map_version(path)
        if _version_tuple(version) < MIN_MAP_VERSION:
            raise DatasetError(
                f"map expansion {path} is version {version}; the devkit needs v1.3 or later "
                f"(download the current map expansion from {_DOWNLOAD})"
            )


def check_split(split: str, version: str) -> None:
    """``split`` is a devkit split that exists for ``version``."""
    if split not in DEVKIT_SPLITS:
        raise DatasetError(f"unknown nuScenes split '{split}'; devkit splits: {', '.join(DEVKIT_SPLITS)}")
    mini = split.startswith("mini_")
    if mini != version.endswith("mini"):
        want = "v1.0-mini" if mini else "v1.0-trainval (or v1.0-test for 'test')"
        raise DatasetError(
            f"nuScenes split '{split}' is not part of version '{version}'; it needs {want} "
            "(set data.nuscenes.version, or data.nuscenes.splits, e.g. {train: mini_train, val: mini_val})"
        )

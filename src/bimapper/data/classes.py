"""The class registry: class names, channel order and display colours of every label set.

Channel order is fixed here and nowhere else (SPEC section 2): the nuScenes-map / synthetic-map
set has a background channel 0; the Cam2BEV set has none (every cell has a class).
"""

from __future__ import annotations

from dataclasses import dataclass

from bimapper.registry import Registry

__all__ = ["ClassSet", "CLASS_SETS", "get_class_set"]

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class ClassSet:
    """An ordered label set. ``names[i]`` is channel ``i``; ``colours[i]`` its RGB display colour.

    ``background`` is the index of the background channel, or None where there is none.
    ``foreground`` lists the channels that count as foreground for AML and the "all classes" mean.
    """

    name: str
    names: tuple[str, ...]
    colours: tuple[RGB, ...]
    background: int | None
    foreground: tuple[int, ...]

    def __post_init__(self) -> None:
        assert len(self.names) == len(self.colours) == len(set(self.names)), self.name
        assert all(0 <= i < len(self.names) for i in self.foreground), self.name

    @property
    def num_classes(self) -> int:
        """Channels of a one-hot map, background included."""
        return len(self.names)

    def index(self, class_name: str) -> int:
        """Channel of ``class_name`` (ValueError naming the known classes otherwise)."""
        try:
            return self.names.index(class_name)
        except ValueError:
            raise ValueError(f"class set '{self.name}' has no class '{class_name}'; classes: {self.names}") from None


CLASS_SETS: Registry[ClassSet] = Registry("class set")

CLASS_SETS.register(
    "nuscenes-map",
    ClassSet(
        name="nuscenes-map",
        names=("background", "divider", "ped_crossing", "boundary"),
        colours=((0, 0, 0), (255, 179, 0), (31, 120, 255), (230, 25, 75)),
        background=0,
        foreground=(1, 2, 3),
    ),
)
# Cam2BEV colours are the dataset's own palette colours of each class (SPEC section 7).
CLASS_SETS.register(
    "cam2bev",
    ClassSet(
        name="cam2bev",
        names=("road", "vehicle", "static"),
        colours=((128, 64, 128), (0, 0, 142), (70, 70, 70)),
        background=None,
        foreground=(0, 1),
    ),
)
CLASS_SETS.register(
    "cam2bev-occluded",
    ClassSet(
        name="cam2bev-occluded",
        names=("road", "vehicle", "static", "occluded"),
        colours=((128, 64, 128), (0, 0, 142), (70, 70, 70), (150, 150, 150)),
        background=None,
        foreground=(0, 1),
    ),
)


def get_class_set(name: str) -> ClassSet:
    """The registered class set ``name`` (ConfigError listing the known sets otherwise)."""
    return CLASS_SETS.get(name)

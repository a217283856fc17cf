"""The class registry: class names, channel order and display colours of every label set.

Channel order is fixed here and nowhere else (SPEC section 2): the nuScenes-map / synthetic-map
set has a background channel 0; the Cam2BEV set has none (every cell has a class).
"""

from __future__ import annotations

from dataclasses import dataclass

from bimapper.registry import Registry

__all__ = ["ClassSet", "CLASS_SETS", "PROTOCOLS", "get_class_set"]

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class ClassSet:
    """An ordered label set. ``names[i]`` is channel ``i``; ``colours[i]`` its RGB display colour.

    The evaluation semantics are members, so no code keys protocol rules on class names:

    * ``protocol``: how predictions are scored: ``hdmapnet`` (per-class IoU over the split, IoU by
      distance band and Chamfer distance, SPEC section 6) or ``cam2bev`` (IoU from one confusion
      matrix over the split);
    * ``background``: the background channel, or None where every cell has a class;
    * ``scored``: the channels whose IoU is reported and averaged into the mIoU;
    * ``ignored``: channels that are predicted but never scored (Cam2BEV's occluded class); a set
      without such a channel masks those cells out instead;
    * ``aml_foreground``: the default foreground channels of the AML teacher masks.
    """

    name: str
    names: tuple[str, ...]
    colours: tuple[RGB, ...]
    protocol: str
    background: int | None
    scored: tuple[int, ...]
    aml_foreground: tuple[int, ...]
    ignored: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        k = len(self.names)
        assert k == len(self.colours) == len(set(self.names)), self.name
        assert self.protocol in PROTOCOLS, self.name
        for members in (self.scored, self.aml_foreground, self.ignored):
            assert all(0 <= i < k for i in members), self.name
        assert not set(self.scored) & set(self.ignored) and self.background not in self.scored, self.name

    @property
    def scored_names(self) -> tuple[str, ...]:
        return tuple(self.names[i] for i in self.scored)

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


PROTOCOLS = ("hdmapnet", "cam2bev")
"""The evaluation protocols (SPEC section 6) a class set can name."""

CLASS_SETS: Registry[ClassSet] = Registry("class set")

CLASS_SETS.register(
    "nuscenes-map",
    ClassSet(
        name="nuscenes-map",
        names=("background", "divider", "ped_crossing", "boundary"),
        colours=((0, 0, 0), (255, 179, 0), (31, 120, 255), (230, 25, 75)),
        protocol="hdmapnet",
        background=0,
        scored=(1, 2, 3),
        aml_foreground=(1, 2, 3),
    ),
)
# Cam2BEV colours are the dataset's own palette colours of each class (SPEC section 7).
CLASS_SETS.register(
    "cam2bev",
    ClassSet(
        name="cam2bev",
        names=("road", "vehicle", "static"),
        colours=((128, 64, 128), (0, 0, 142), (70, 70, 70)),
        protocol="cam2bev",
        background=None,
        scored=(0, 1, 2),
        aml_foreground=(0, 1),
    ),
)
CLASS_SETS.register(
    "cam2bev-occluded",
    ClassSet(
        name="cam2bev-occluded",
        names=("road", "vehicle", "static", "occluded"),
        colours=((128, 64, 128), (0, 0, 142), (70, 70, 70), (150, 150, 150)),
        protocol="cam2bev",
        background=None,
        scored=(0, 1, 2),
        aml_foreground=(0, 1),
        ignored=(3,),
    ),
)


def get_class_set(name: str) -> ClassSet:
    """The registered class set ``name`` (ConfigError listing the known sets otherwise)."""
    return CLASS_SETS.get(name)

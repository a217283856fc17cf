import pytest

from bimapper.data import CLASS_SETS, get_class_set
from bimapper.errors import ConfigError


def test_channel_orders_follow_the_spec():
    nus = get_class_set("nuscenes-map")
    assert nus.names == ("background", "divider", "ped_crossing", "boundary")
    assert nus.background == 0 and nus.num_classes == 4
    c2b = get_class_set("cam2bev")
    assert c2b.names == ("road", "vehicle", "static") and c2b.background is None
    assert c2b.colours[0] == (128, 64, 128) and c2b.colours[1] == (0, 0, 142)
    assert get_class_set("cam2bev-occluded").colours[3] == (150, 150, 150)


def test_evaluation_semantics_are_members():
    nus, c2b, occ = (get_class_set(n) for n in ("nuscenes-map", "cam2bev", "cam2bev-occluded"))
    assert nus.protocol == "hdmapnet" and nus.scored_names == ("divider", "ped_crossing", "boundary")
    assert nus.aml_foreground == (1, 2, 3) and nus.ignored == ()
    assert c2b.protocol == "cam2bev" and c2b.scored_names == ("road", "vehicle", "static") and c2b.ignored == ()
    assert c2b.aml_foreground == (c2b.index("road"), c2b.index("vehicle"))
    # the occluded channel is predicted (a 4th class) but never scored
    assert occ.scored == c2b.scored and occ.ignored == (occ.index("occluded"),) and occ.num_classes == 4


def test_unknown_names_are_clear_errors():
    with pytest.raises(ConfigError, match="unknown class set 'kitti'; known: cam2bev"):
        get_class_set("kitti")
    with pytest.raises(ValueError, match="no class 'lane'"):
        get_class_set("nuscenes-map").index("lane")
    assert "nuscenes-map" in CLASS_SETS

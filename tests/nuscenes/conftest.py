import pytest

# the synthetic world that gets exported: 1 train + 1 val scene of 2 keyframes, one town each
SYNTH = [
    "data.synthetic.scenes={train: 1, val: 1, test: 1}",
    "data.synthetic.frames=2",
    "data.synthetic.towns={train: 1, val: 1, test: 1}",
]
# reading it back through the devkit
NUSC = [
    "data.dataset=nuscenes",
    "data.nuscenes.version=v1.0-mini",
    "data.nuscenes.splits={train: mini_train, val: mini_val, test: mini_val}",
]


@pytest.fixture(scope="session")
def export_root(tmp_path_factory):
    """A nuScenes-format export of a tiny synthetic world (through the library), shared by the session."""
    from bimapper.config import load_config
    from bimapper.synthetic.export.nuscenes import export_config, export_nuscenes

    root = tmp_path_factory.mktemp("nuscenes-export")
    export_nuscenes(export_config(load_config("synthetic-demo", SYNTH)), root)
    return root


@pytest.fixture(scope="session")
def nusc_overrides(export_root):
    return SYNTH + NUSC + [f"data.root={export_root}"]

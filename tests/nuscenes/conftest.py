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
    """A nuScenes-format export of a tiny synthetic world (through the CLI), shared by the session."""
    from bimapper.cli import main

    root = tmp_path_factory.mktemp("nuscenes-export")
    sets = sum([["--set", o] for o in SYNTH], [])
    assert main(["export-nuscenes", "--config", "synthetic-demo", *sets, "--out", str(root)]) == 0
    return root


@pytest.fixture(scope="session")
def nusc_overrides(export_root):
    return SYNTH + NUSC + [f"data.root={export_root}"]

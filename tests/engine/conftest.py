import pytest

TINY = [
    "data.synthetic.scenes={train: 2, val: 1, test: 1}",
    "data.synthetic.frames=2",
    "data.synthetic.towns={train: 1, val: 1, test: 1}",
    "gt.line_width=2",
    "train.epochs=2",
    "train.samples_per_epoch=2",
    "train.batch_size=2",
    "train.num_workers=0",
    "train.val_samples=2",
    "train.log_every_n_steps=1",
    "model.aml.start_epoch=1",
]


@pytest.fixture(scope="session")
def tiny_overrides(tmp_path_factory):
    """The tiny preset on a tiny synthetic set, with shared render and GT caches."""
    root = tmp_path_factory.mktemp("tiny-data")
    return TINY + [f"data.synthetic.cache={root / 'data'}", f"gt.cache={root / 'gt'}"]


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory, tiny_overrides):
    """One tiny training run through the library (2 epochs, crossing the AML start epoch)."""
    from bimapper.config import load_config
    from bimapper.engine import train

    run = tmp_path_factory.mktemp("run")
    train(load_config("tiny-cpu", tiny_overrides), run, enable_progress_bar=False)
    return run


@pytest.fixture(scope="session")
def trained_onnx(trained_run, tmp_path_factory):
    """The tiny run's checkpoint exported once through the CLI (``export-onnx``), shared by the ONNX tests."""
    pytest.importorskip("onnxruntime", reason="the deploy extra (make install-dev installs it)")
    from bimapper.cli import main

    path = tmp_path_factory.mktemp("onnx") / "model.onnx"
    assert (
        main(["export-onnx", "--checkpoint", str(trained_run / "checkpoints" / "last.ckpt"), "--out", str(path)]) == 0
    )
    return path

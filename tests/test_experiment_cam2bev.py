"""Table 8's path through the experiment runner: a Cam2BEV config without a data.root trains on the
synthetic world's Cam2BEV export, made once per settings and redone when cut short."""

import json

import pytest

from bimapper.config import load_config, with_overrides
from bimapper.experiments import load_experiment, run_experiment
from bimapper.synthetic.export.cached import cam2bev_export_folder, ensure_cam2bev_export

TINY = """base: cam2bev-tiny
data:
  synthetic: {scenes: {train: 1, val: 1, test: 1}, frames: 2, towns: {train: 1, val: 1, test: 1}}
train: {epochs: 1, samples_per_epoch: 2, batch_size: 2, num_workers: 0, val_samples: 2}
"""


@pytest.mark.slow
def test_cam2bev_rows_train_on_one_shared_export_of_the_synthetic_world(tmp_path):
    (tmp_path / "tiny.yaml").write_text(TINY)
    (tmp_path / "t8.yaml").write_text(
        "base: tiny.yaml\nseeds: [0]\nvariants:\n  - {name: bimapper}\n  - {name: ipm_cb, config: [models/ipm_cb]}\n"
    )
    records = run_experiment(load_experiment(tmp_path / "t8.yaml"), tmp_path / "results", tmp_path / "runs", echo=print)
    exports = sorted((tmp_path / "runs" / "_cache").glob("cam2bev-*"))
    assert [p.name.split("-")[1] for p in exports] == ["seed0"]  # one export for both rows
    marker = json.loads((exports[0] / "export.json").read_text())
    assert marker["samples"] == 4 and marker["settings"]["format"] == "cam2bev-1_FRLR"
    assert sorted(p.name for p in (exports[0] / "val").iterdir()) == [
        "bev", "bev+occlusion", "front", "left", "rear", "right"
    ]  # fmt: skip
    for record, model in zip(records, ("bimapper", "ipm_cb"), strict=True):
        m = record["metrics"]
        assert (m["dataset"], m["model"], m["classes"], m["samples"]) == (
            "cam2bev",
            model,
            ["road", "vehicle", "static"],
            2,
        )


def test_an_export_cut_short_is_done_again_and_a_finished_one_reused(tmp_path):
    cfg = with_overrides(
        load_config("cam2bev-tiny"),
        ["data.synthetic.scenes={train: 1, val: 1, test: 1}", "data.synthetic.frames=1",
         "data.synthetic.towns={train: 1, val: 1, test: 1}"],
    )  # fmt: skip
    out = cam2bev_export_folder(cfg, tmp_path)
    assert out == cam2bev_export_folder(with_overrides(cfg, ["data.root=/elsewhere"]), tmp_path)
    assert out != cam2bev_export_folder(with_overrides(cfg, ["data.synthetic.frames=2"]), tmp_path)
    assert out != cam2bev_export_folder(with_overrides(cfg, ["seed=1"]), tmp_path)
    (out / "train").mkdir(parents=True)
    (out / "train" / "partial.png").write_bytes(b"")  # an export killed before its marker
    assert ensure_cam2bev_export(cfg, tmp_path) == out
    assert not (out / "train" / "partial.png").exists() and len(list((out / "val" / "bev").iterdir())) == 1
    stamp = (out / "export.json").stat().st_mtime_ns
    assert ensure_cam2bev_export(cfg, tmp_path) == out and (out / "export.json").stat().st_mtime_ns == stamp

"""HDMapNet's instance and direction heads: targets, losses and post-processing against hand-computed
numbers and hand-drawn rasters, and HDMapNet's own AP on hand-made cases."""

import numpy as np
import pytest
import torch

from bimapper.config import VectorHeadConfig, load_config
from bimapper.data.classes import get_class_set
from bimapper.geometry import BEVGrid
from bimapper.gt.raster import direction_bin, direction_raster, rasterise
from bimapper.gt.vectors import MapVector
from bimapper.losses.vector import direction_loss, direction_target, discriminative_loss
from bimapper.metrics.hdmapnet_ap import HDMapNetAPAccumulator, hdmapnet_sample_ap, instance_cells
from bimapper.metrics.vector_ap import Polyline, chamfer_distance, resample_polyline
from bimapper.models import build_model
from bimapper.vectors import predicted_polylines, vector_source
from tests.table_rows import ROWS as TABLE_ROWS

GRID = BEVGrid((-30.0, 30.0, 0.375), (-15.0, 15.0, 0.375))  # 80 x 160 cells
CLASSES = get_class_set("nuscenes-map")


def test_direction_bins_of_the_four_axes_and_the_raster_keeps_each_vector_s_bin():
    steps = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [np.cos(0.5), np.sin(0.5)], [1.0, -0.01]])
    assert direction_bin(steps).tolist() == [1, 10, 19, 28, 4, 1]  # 0.5 rad = 28.6 deg -> the 30-degree bin
    vectors = [
        MapVector(1, np.array([[-20.0, 5.0], [20.0, 5.0]]), 1),  # along +x
        MapVector(1, np.array([[10.0, -12.0], [10.0, -2.0]]), 2),  # along +y
        MapVector(3, np.array([[20.0, -8.0], [-20.0, -8.0]]), 3),  # along -x
    ]
    index, instances = rasterise(vectors, GRID, 5, 4)
    d = direction_raster(vectors, GRID, index, 5)
    assert set(np.unique(d[instances == 1])) == {1}
    assert set(np.unique(d[instances == 2])) == {10}
    assert set(np.unique(d[instances == 3])) == {19}
    assert np.array_equal(d > 0, index > 0)  # a bin exactly on the drawn cells


def test_direction_target_is_two_hot_forward_and_reverse_and_the_loss_of_uniform_logits():
    t = direction_target(torch.tensor([[[1, 0, 3]]], dtype=torch.uint8), bins=4)  # (1, 5, 1, 3)
    assert t[0, :, 0, 0].tolist() == [0.0, 0.5, 0.0, 0.5, 0.0]  # bin 1 and bin 3 (half a turn away)
    assert t[0, :, 0, 1].tolist() == [1.0, 0.0, 0.0, 0.0, 0.0]  # no line
    assert t[0, :, 0, 2].tolist() == [0.0, 0.5, 0.0, 0.5, 0.0]
    # uniform logits over 5 channels: p = 0.2; three zero targets -log 0.8, two halves -(log 0.2 + log 0.8) / 2
    expected = (3 * -np.log(0.8) + 2 * -(0.5 * np.log(0.2) + 0.5 * np.log(0.8))) / 5
    loss = direction_loss(torch.zeros(1, 5, 1, 3), torch.tensor([[[1, 0, 3]]], dtype=torch.uint8))
    assert float(loss) == pytest.approx(expected, rel=1e-5)  # the no-line cell does not count


def test_discriminative_loss_against_hand_computed_terms():
    # one sample, 1-D embeddings; class 1: instance 1 at cells (0, 2) -> mean 1, instance 2 at (3, 3) -> mean 3
    emb = torch.tensor([[[[0.0, 2.0, 3.0, 3.0, 7.0]]]])  # (1, 1, 1, 5)
    inst = torch.tensor([[[1, 1, 2, 2, 0]]])
    cls = torch.tensor([[[1, 1, 1, 1, 0]]])
    t = discriminative_loss(emb, inst, cls, (1, 2, 3), delta_v=0.5, delta_d=3.0)
    assert float(t["var"]) == pytest.approx((0.25 + 0.0) / 2)  # (|0 - 1| - 0.5)^2 = 0.25 per cell of instance 1
    assert float(t["dist"]) == pytest.approx(16.0)  # (2 * 3 - |1 - 3|)^2
    assert float(t["reg"]) == pytest.approx(2.0)  # mean(|1|, |3|)
    # the same instances as two classes: no push between classes
    t2 = discriminative_loss(emb, inst, torch.tensor([[[1, 1, 3, 3, 0]]]), (1, 2, 3), 0.5, 3.0)
    assert float(t2["dist"]) == 0.0 and float(t2["var"]) == pytest.approx(0.25)
    # far-apart means and tight instances cost nothing
    t3 = discriminative_loss(torch.tensor([[[[0.0, 0.2, 9.0, 9.1, 0.0]]]]), inst, cls, (1,), 0.5, 3.0)
    assert float(t3["var"]) == 0.0 and float(t3["dist"]) == 0.0


def _perfect_heads(index: np.ndarray, instances: np.ndarray, direction: np.ndarray):
    """Probabilities, embeddings and direction logits a perfect model would give for these targets."""
    probs = (index[None] == np.arange(4)[:, None, None]).astype(np.float32)
    centres = np.random.default_rng(0).normal(size=(instances.max() + 1, 16)) * 10
    emb = centres[instances].transpose(2, 0, 1).astype(np.float32)
    logits = np.zeros((37, *index.shape), np.float32)
    rows, cols = np.indices(index.shape)
    logits[direction, rows, cols] = 5.0
    back = np.where(direction > 0, (direction - 1 + 18) % 36 + 1, 0)
    logits[back, rows, cols] = 5.0  # the two-hot target: both senses
    return probs, {"embedding": emb, "direction_logits": logits}


def test_perfect_heads_give_one_polyline_per_instance_through_a_corner_and_beside_a_parallel_line():
    vectors = [
        MapVector(1, np.array([[-20.0, 2.0], [20.0, 2.0]]), 1),
        MapVector(1, np.array([[-20.0, 5.0], [20.0, 5.0]]), 2),  # 3 m beside it: another instance
        MapVector(3, np.array([[-25.0, -10.0], [5.0, -10.0], [5.0, 0.0]]), 3),  # a right-angle corner
    ]
    index, instances = rasterise(vectors, GRID, 5, 4)
    probs, heads = _perfect_heads(index, instances, direction_raster(vectors, GRID, index, 5))
    assert vector_source(heads) == "heads" and vector_source(None) == "vectoriser"
    lines = predicted_polylines(probs, GRID, CLASSES, heads, VectorHeadConfig())
    assert sorted(p.cls for p in lines) == [1, 1, 3]
    for v in vectors:
        (match,) = [
            p
            for p in lines
            if p.cls == v.cls and chamfer_distance(resample_polyline(p.points), resample_polyline(v.points)) < 0.5
        ]
        ends = (match.points[0], match.points[-1])
        assert min(np.linalg.norm(e - v.points[0]) for e in ends) < 1.0  # end to end, within about a line width
        assert min(np.linalg.norm(e - v.points[-1]) for e in ends) < 1.0
        assert match.score == pytest.approx(1.0)
    # the vectoriser alone joins the two dividers nowhere either, but the heads split what touches:
    touching = [
        MapVector(1, np.array([[-20.0, 2.0], [0.0, 2.0]]), 1),
        MapVector(1, np.array([[0.0, 2.0], [20.0, 2.0]]), 2),
    ]
    index, instances = rasterise(touching, GRID, 5, 4)
    probs, heads = _perfect_heads(index, instances, direction_raster(touching, GRID, index, 5))
    assert len(predicted_polylines(probs, GRID, CLASSES, None)) == 1  # one skeleton
    assert len(predicted_polylines(probs, GRID, CLASSES, heads, VectorHeadConfig())) == 2  # two instances


def _line(x0, y0, x1, y1, cls=1, score=1.0):
    return Polyline(cls, np.array([[x0, y0], [x1, y1]], float), score)


def test_hdmapnet_ap_perfect_shifted_and_its_ascending_confidence_order():
    grid = BEVGrid((-10.0, 10.0, 0.1), (-5.0, 5.0, 0.1))
    gt = [_line(-8, 0, 8, 0)]
    cells = lambda ps: instance_cells(ps, grid, 1)  # noqa: E731
    assert hdmapnet_sample_ap(cells(gt), np.ones(1), cells(gt)).tolist() == [1.0, 1.0, 1.0]
    # shifted 0.3 m: every nearest distance 0.3; clamped at 0.2 it is 0.2, not below it: no match
    shifted = [_line(-8, 0.3, 8, 0.3)]
    assert hdmapnet_sample_ap(cells(shifted), np.ones(1), cells(gt)).tolist() == [0.0, 1.0, 1.0]
    # a true positive (score 0.9) and a false positive (0.1): the code's ascending order puts the false
    # one first, so precision is 0 then 1/2 at recall 1 -> AP 0.5 (a descending order would give 1)
    both = [_line(-8, 0, 8, 0, score=0.9), _line(-8, 4, 8, 4, score=0.1)]
    ap = hdmapnet_sample_ap(cells(both), np.array([0.9, 0.1]), cells(gt))
    assert ap.tolist() == pytest.approx([0.5, 0.5, 0.5])
    # nothing predicted, or nothing to find: 0; neither: the pair does not count
    acc = HDMapNetAPAccumulator({1: "divider", 3: "boundary"}, grid, thickness=1)
    acc.update(gt, gt)
    acc.update([], gt)
    acc.update([_line(-8, 0, 8, 0, cls=3)], [])
    r = acc.compute()
    assert r["ap"]["divider"] == {"0.2": 0.5, "0.5": 0.5, "1": 0.5} and r["ap_class"]["boundary"] == 0.0
    assert r["map"] == pytest.approx(0.25) and r["definition"] == "hdmapnet"


def test_heads_are_built_last_and_every_model_outputs_them():
    cfg = load_config("tiny-cpu", ["model.vector.enabled=true"])
    torch.manual_seed(0)
    a = build_model(load_config("tiny-cpu")).state_dict()
    torch.manual_seed(0)
    m = build_model(cfg)
    b = m.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)  # the same initialisation; the heads come last
    assert {k.split(".")[0] for k in b if k not in a} == {"vector_heads"}
    for name in ("lv_only", "ipm_cb", "gv_only"):
        model = build_model(
            load_config("tiny-cpu", ["model.vector.enabled=true", f"model.name={name}", "model.aml.mode=off"])
        )
        assert model.vector_on


def test_a_gt_cache_entry_written_without_directions_is_completed_when_the_heads_need_them(tmp_path):
    from bimapper.engine.data import make_dataset
    from bimapper.engine.pictures import gt_provider

    sets = [
        "data.synthetic.scenes={train: 1, val: 1, test: 1}",
        "data.synthetic.frames=1",
        "data.synthetic.towns={train: 1, val: 1, test: 1}",
        f"gt.cache={tmp_path / 'gt'}",
    ]
    plain = gt_provider(load_config("tiny-cpu", sets))
    sample = make_dataset(load_config("tiny-cpu", [*sets, "gt.cache=null"]), "train").dataset[0]
    assert "direction" not in plain.targets(sample)  # written without
    heads = gt_provider(load_config("tiny-cpu", [*sets, "model.vector.enabled=true"]))
    assert heads.key(sample) == plain.key(sample)  # the same entry
    t = heads.targets(sample)
    assert t["direction"].shape == t["bev_index"].shape and np.array_equal(t["direction"] > 0, t["bev_index"] > 0)
    assert np.array_equal(heads.read(heads.path(heads.key(sample)))["direction"], t["direction"])  # stored now
    assert "direction" in plain.targets(sample)  # and a plain reader still reads the entry


ROWS = ["bimapper", "gv_only", "lv_only", *TABLE_ROWS]  # every model row (configs/models/<row>.yaml)


@pytest.fixture(scope="module")
def heads_batch(tmp_path_factory):
    """One synthetic sample with the heads' targets (instance ids, direction bins)."""
    from bimapper.data.batch import collate
    from bimapper.engine.data import make_dataset

    sets = [
        "data.synthetic.scenes={train: 1, val: 1, test: 1}",
        "data.synthetic.frames=1",
        "data.synthetic.towns={train: 1, val: 1, test: 1}",
        "data.synthetic.cache=null",
        f"gt.cache={tmp_path_factory.mktemp('heads-gt')}",
        "model.vector.enabled=true",
    ]
    return sets, collate([make_dataset(load_config("tiny-cpu", sets), "train")[0]])


@pytest.mark.parametrize("row", ROWS)
def test_every_model_row_takes_a_training_step_with_the_heads(heads_batch, row):
    from bimapper.losses import BiMapperLoss

    common, batch = heads_batch
    assert (batch["bev_direction"] > 0).any() and (batch["bev_instance"] > 0).any()
    cfg = load_config(["tiny-cpu", f"models/{row}"], common)
    torch.manual_seed(0)
    model = build_model(cfg)
    out = model(batch)
    assert out["embedding"].shape[-2:] == out["direction_logits"].shape[-2:] == out["bev_logits"].shape[-2:]
    terms = BiMapperLoss(cfg)(out, batch, 0)
    assert all(torch.isfinite(terms[k]) for k in ("direction", "embed_var", "embed_dist", "loss"))
    terms["loss"].backward()
    for head in (model.vector_heads.embed, model.vector_heads.direction):
        assert head.head.weight.grad.abs().sum() > 0

"""Temporal memory end to end: the streaming order, a tiny streaming training, streaming evaluation,
and a model without memory unchanged."""

import pytest
import torch

from bimapper.config import load_config
from bimapper.data.classes import get_class_set
from bimapper.engine.sampling import StreamSampler
from bimapper.errors import ConfigError
from bimapper.models import build_model
from tests.engine.drive_files import write_drive


def test_each_slot_walks_its_scenes_frame_by_frame():
    s = StreamSampler([3] * 5, slots=2, seed=0)
    order = list(s)
    batches = [order[i : i + 2] for i in range(0, len(order), 2)]
    for slot in range(2):
        walk = [b[slot] for b in batches]
        scenes = [i // 3 for i in walk]
        frames = [i % 3 for i in walk]
        assert frames == [0, 1, 2] * (len(walk) // 3)  # whole scenes, in frame order
        assert len(set(scenes)) == len(walk) // 3
    assert len(s) == len(order) and len(order) % 2 == 0
    s.set_epoch(1)
    assert list(s) != order  # another epoch, another deal of scenes
    evaluation = list(StreamSampler([3] * 4, 1, shuffle=False))
    assert evaluation == list(range(12))
    # scenes of different lengths (nuScenes): each walk stays inside its scenes, in frame order
    uneven = StreamSampler([2, 4, 3], 1, shuffle=False)
    assert list(uneven) == list(range(9))
    with pytest.raises(ValueError, match="2 scenes for 4 batch slots"):
        StreamSampler([3, 3], 4)


def test_split_scenes_are_dealt_as_sub_sequences_in_frame_order():
    # 3 scenes of 5 frames cut in 2: runs of 3 and 2 frames; 6 runs dealt to 2 slots
    s = StreamSampler([5] * 3, slots=2, seed=0, split=2)
    assert s.scene_indices == [[0, 1, 2], [3, 4], [5, 6, 7], [8, 9], [10, 11, 12], [13, 14]]
    order = list(s)
    walks = [order[0::2], order[1::2]]
    dealt = sorted(i for w in walks for i in w)
    assert len(dealt) == len(set(dealt))  # no frame twice
    for walk in walks:  # each walk: whole runs one after the other, every run in frame order
        runs = [r for r in s.scene_indices if r[0] in walk]
        assert sorted(walk) == sorted(i for r in runs for i in r)
        for r in runs:
            at = walk.index(r[0])
            assert walk[at : at + len(r)] == r
    assert StreamSampler([5] * 2, 1, split=9).scene_indices == [[i] for i in range(10)]  # at most one per frame
    assert list(StreamSampler([5] * 2, 1, shuffle=False, split=2)) == list(range(10))  # evaluation: whole scenes
    with pytest.raises(ValueError, match="2 sub-sequences \\(scenes cut in 2\\) for 4 batch slots"):
        StreamSampler([3], 4, split=2)


def test_a_model_without_memory_is_the_one_before(tiny_overrides):
    plain = build_model(load_config("tiny-cpu", tiny_overrides))
    torch.manual_seed(0)
    a = build_model(load_config("tiny-cpu", tiny_overrides)).state_dict()
    torch.manual_seed(0)
    b = build_model(load_config("tiny-cpu", [*tiny_overrides, "model.temporal.enabled=true"])).state_dict()
    assert not any(k.startswith("memory.") for k in plain.state_dict())
    assert all(torch.equal(a[k], b[k]) for k in a)  # the same initialisation; the memory comes last
    assert {k for k in b if k not in a} and all(k.startswith("memory.") for k in b if k not in a)


def test_a_residual_memory_starts_as_its_single_frame_model_and_can_learn(tiny_overrides):
    from bimapper.data.batch import collate
    from bimapper.engine.data import make_dataset

    cfg = load_config("tiny-cpu", [*tiny_overrides, "model.temporal.enabled=true", "model.temporal.residual=true"])
    ds = make_dataset(cfg, "val")
    first, second = collate([ds[0]]), collate([ds[1]])
    torch.manual_seed(0)
    plain = build_model(load_config("tiny-cpu", tiny_overrides)).eval()
    torch.manual_seed(0)
    model = build_model(cfg).eval()
    with torch.no_grad():
        state = model(first)["memory"]
        carried = model(second, state)
    # the decoder reads x + W_o state with W_o zero: the single-frame model's logits, memory or not
    assert torch.equal(carried["bev_logits"], plain(second)["bev_logits"])
    assert carried["memory"]["state"].abs().amax() > 0  # the state itself is carried
    model.train()
    model(second, state)["bev_logits"].square().mean().backward()
    assert model.memory.out.weight.grad.abs().amax() > 0  # so training can open the memory's path
    _, new_state = model.step(second, state["state"], torch.eye(3, dtype=torch.float64)[None], torch.tensor([False]))
    assert new_state.shape == state["state"].shape


def test_a_single_frame_model_trains_in_the_streaming_order_on_request(tiny_overrides):
    from bimapper.engine.data import BiMapperData, scene_lengths

    cfg = load_config("tiny-cpu", [*tiny_overrides, "train.stream_order=true", "train.samples_per_epoch=4"])
    assert not cfg.model.temporal.enabled
    loader = BiMapperData(cfg).train_dataloader()
    assert isinstance(loader.sampler, StreamSampler)
    first, second = (batch["meta"] for _, batch in zip(range(2), loader, strict=False))
    for a, b in zip(first, second, strict=True):  # each slot: the next frame of its scene
        assert (b["scene"], b["frame"]) == (a["scene"], a["frame"] + 1)
    cut = BiMapperData(
        load_config("tiny-cpu", [*tiny_overrides, "train.stream_order=true", "model.temporal.seq_split=2"])
    )
    assert len(cut.train_dataloader().sampler.scene_indices) == 2 * len(loader.sampler.scene_indices)
    plain = BiMapperData(load_config("tiny-cpu", tiny_overrides)).train_dataloader()
    assert not isinstance(plain.sampler, StreamSampler)
    with pytest.raises(ConfigError, match="train.stream_order: data.dataset 'cam2bev' has no scene sequences"):
        scene_lengths(load_config("cam2bev-tiny", ["train.stream_order=true"]), "train")


@pytest.mark.slow
def test_a_temporal_model_trains_streaming_and_evaluates_with_its_state_carried(tiny_overrides, tmp_path):
    from bimapper.engine import train
    from bimapper.engine.evaluate import evaluate
    from bimapper.engine.predict import Predictor

    sets = [
        *tiny_overrides,
        "model.temporal.enabled=true",
        "data.synthetic.frames=3",
        "data.synthetic.cache=null",
        "train.samples_per_epoch=4",
    ]
    cfg = load_config("tiny-cpu", sets)
    trainer, task = train(cfg, tmp_path / "run", enable_progress_bar=False)
    assert trainer.current_epoch == 2 and (tmp_path / "run" / "checkpoints" / "last.ckpt").is_file()
    predictor = Predictor.from_checkpoint(tmp_path / "run" / "checkpoints" / "last.ckpt")
    assert predictor.model.temporal
    from bimapper.data.batch import collate
    from bimapper.engine.data import make_dataset

    ds = make_dataset(cfg, "val")
    first = predictor.forward(collate([ds[0]]))
    second = predictor.forward(collate([ds[1]]), first["memory"])  # the next frame, state carried
    alone = predictor.forward(collate([ds[1]]))
    assert not torch.allclose(second["bev_logits"], alone["bev_logits"])
    third = predictor.forward(collate([ds[0]]), second["memory"])  # back to frame 0: not the next frame
    assert torch.allclose(third["bev_logits"], first["bev_logits"], atol=1e-5)  # so it restarted
    metrics = evaluate(predictor, cfg, "val")
    assert metrics["samples"] == len(ds) and 0 <= metrics["miou"] <= 1 and metrics["memory"] == "carry"
    # restarted at every frame, the model sees no state (its single-frame score); carried, each frame
    # gets the state its predecessor returned
    from bimapper.engine.evaluate import accumulate
    from bimapper.metrics import BEVMetrics

    class Spy:
        def __init__(self):
            self.given, self.returned = [], []

        def forward(self, batch, memory=None):
            out = predictor.forward(batch, memory)
            self.given.append(memory)
            self.returned.append(out["memory"])
            return out

    batches = [collate([ds[i]]) for i in range(len(ds))]

    def score(memory):
        spy = Spy()
        m = BEVMetrics(get_class_set(cfg.data.classes), cfg.grid.build(), chamfer=False)
        return accumulate(spy, batches, m, memory=memory)["iou"], spy

    carried, spy = score("carry")
    assert carried == pytest.approx(metrics["iou"], abs=1e-6)
    assert spy.given[0] is None and all(g is r for g, r in zip(spy.given[1:], spy.returned[:-1], strict=True))
    restarted, spy = score("reset")
    assert spy.given == [None] * len(ds)
    reset = evaluate(predictor, cfg, "val", tmp_path / "reset", memory="reset")
    assert reset["iou"] == pytest.approx(restarted, abs=1e-6) and reset["memory"] == "reset"
    assert "memory restarted at every frame" in (tmp_path / "reset" / "metrics.md").read_text()
    with pytest.raises(ConfigError, match="--memory: expected one of"):
        evaluate(predictor, cfg, "val", memory="off")
    from bimapper.engine.data import scene_lengths

    assert scene_lengths(cfg, "train") == [3, 3]
    with pytest.raises(ConfigError, match="Cam2BEV's samples are single frames"):
        scene_lengths(load_config("cam2bev-tiny", ["model.temporal.enabled=true"]), "train")


def test_the_memory_restarts_after_a_time_gap_beyond_the_bound(tiny_overrides):
    from bimapper.data.batch import collate
    from bimapper.engine.data import make_dataset

    cfg = load_config("tiny-cpu", [*tiny_overrides, "model.temporal.enabled=true", "model.temporal.max_gap_s=1.0"])
    ds = make_dataset(cfg, "val")
    first, second = collate([ds[0]]), collate([ds[1]])
    assert [first["meta"][0]["timestamp"], second["meta"][0]["timestamp"]] == [0.0, 0.5]  # 2 Hz keyframes
    torch.manual_seed(0)
    model = build_model(cfg).eval()
    with torch.no_grad():
        state = model(first)["memory"]
        carried = model(second, state)["bev_logits"]
        fresh = model(second)["bev_logits"]
        second["meta"][0]["timestamp"] = 1.6  # the next frame, but 1.6 s later: a dropped stream
        late = model(second, state)["bev_logits"]
    assert not torch.allclose(carried, fresh) and torch.allclose(late, fresh, atol=1e-6)


def test_bench_latency_times_the_memory_per_frame_beside_the_single_frame(capsys, tmp_path):
    import json

    from bimapper.cli import main

    args = ["bench", "latency", "--config", "tiny-cpu", "--backends", "eager,memory", "--repeats", "2"]
    threads = torch.get_num_threads()
    other = 1 if threads != 1 else 2
    assert main([*args, "--warmup", "0", "--threads", str(other), "--json", str(tmp_path / "lat.json")]) == 0
    assert torch.get_num_threads() == threads  # the benchmark's thread count does not outlive it
    text = capsys.readouterr().out
    assert "memory" in text and "per frame against eager single-frame" in text and "(other model)" in text
    f = json.loads((tmp_path / "lat.json").read_text())
    assert set(f["median_s"]) == {"eager", "memory"} and f["memory_cost"] > -1 and not f["model_temporal"]
    assert set(f["max_abs_diff_vs_eager"]) == {"eager"} and f["threads"] == other


def test_clips_are_whole_consecutive_frames_of_each_slot():
    from bimapper.engine.module import split_frames

    s = StreamSampler([5] * 4, slots=2, seed=0, clip=2)
    order = list(s)
    assert len(order) == 2 * 10  # each slot walks 2 scenes of 5 frames: 10, five whole clips
    assert len(list(StreamSampler([5] * 4, slots=2, seed=0, clip=3))) == 2 * 9  # cut to 3 whole clips
    batch = {"images": torch.tensor(order[:4]), "meta": [{"i": i} for i in order[:4]]}  # one clip: 2 frames x 2 slots
    first, second = split_frames(batch, 2)
    assert [m["i"] for m in first["meta"]] == first["images"].tolist() == order[:2]
    assert (second["images"] - first["images"]).tolist() == [1, 1]  # each slot's next frame
    with pytest.raises(ValueError, match="walks of 10 frames are shorter than a clip of 11"):
        list(StreamSampler([5] * 4, slots=2, clip=11))


def test_a_clip_back_propagates_through_the_carried_state(tiny_overrides):
    """Two frames as one clip: the same losses as streaming them one by one, but the second frame's
    loss now reaches the first frame's computation through the state (truncated BPTT)."""
    from bimapper.data.batch import collate
    from bimapper.engine.data import make_dataset
    from bimapper.engine.module import clip_forward
    from bimapper.losses import BiMapperLoss

    cfg = load_config("tiny-cpu", [*tiny_overrides, "model.temporal.enabled=true", "model.temporal.clip=2"])
    ds = make_dataset(cfg, "train")
    clip = collate([ds[0], ds[1]])  # scene 0, frames 0 and 1: one slot, frame-major
    torch.manual_seed(0)
    model = build_model(cfg).eval()  # eval: no dropout, BatchNorm fixed, so both ways compute the same
    loss = BiMapperLoss(cfg)
    terms, memory = clip_forward(model.forward, loss, clip, None, 2, 0)
    terms["loss"].backward()
    bptt = {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}
    model.zero_grad()
    streamed, state = [], None
    for frame in (collate([ds[0]]), collate([ds[1]])):  # one-frame gradients: the state detached
        t, state = clip_forward(model.forward, loss, frame, state, 1, 0)
        state = {**state, "state": state["state"].detach()}
        streamed.append(t["loss"])
    (sum(streamed) / 2).backward()
    assert float(terms["loss"].detach()) == pytest.approx(float(sum(streamed).detach() / 2), rel=1e-5)
    one = {n: p.grad for n, p in model.named_parameters() if p.grad is not None}
    before = [n for n in bptt if n.startswith("merge.")]  # the features the memory takes in, frame by frame
    assert before and all(not torch.allclose(bptt[n], one[n]) for n in before)
    assert memory["state"].requires_grad  # the caller detaches it between clips


def test_a_temporal_model_trains_on_clips(tiny_overrides, tmp_path):
    from bimapper.engine import train

    sets = [
        *tiny_overrides,
        "model.temporal.enabled=true",
        "model.temporal.clip=2",
        "data.synthetic.frames=3",
        "data.synthetic.cache=null",
        "train.samples_per_epoch=4",
        "train.epochs=1",
    ]
    trainer, task = train(load_config("tiny-cpu", sets), tmp_path / "run", enable_progress_bar=False)
    assert trainer.global_step == 1  # 2 slots x 2 frames: one clip, one optimiser step
    assert not task._memory["state"].requires_grad  # detached between clips
    rows = (tmp_path / "run" / "csv" / "metrics.csv").read_text()
    assert "train/loss" in rows


def test_the_robustness_suite_streams_a_temporal_model_through_the_named_corruptions(
    tiny_overrides, tmp_path, monkeypatch
):
    import bimapper.robustness.suite as suite
    from bimapper.engine.predict import Predictor
    from bimapper.rigs import load_rig

    cfg = load_config("tiny-cpu", [*tiny_overrides, "model.temporal.enabled=true"])
    predictor = Predictor(build_model(cfg).eval(), cfg, load_rig(cfg.data.rig), "fp32")
    sizes = []
    real = suite.collate
    monkeypatch.setattr(suite, "collate", lambda chunk: (sizes.append(len(chunk)), real(chunk))[1])
    options = suite.RobustnessOptions(("corruptions",), "val", 2, corruptions=("frame_lost",))
    record = suite.run_robustness(predictor, options, tmp_path / "rob", log=lambda m: None)
    assert [r["corruption"] for r in record["corruptions"]] == ["frame_lost"] * 3  # its three severities only
    assert set(sizes) == {1}  # one frame per step, in order
    with pytest.raises(ConfigError, match="corruptions: \\['fogg'\\] unknown"):
        suite.run_robustness(
            predictor, suite.RobustnessOptions(("corruptions",), "val", 1, corruptions=("fogg",)), tmp_path
        )


def test_a_recorded_drive_streams_as_its_scene_does_and_restarts_at_a_pose_jump(tiny_overrides, tmp_path):
    import json

    import numpy as np

    from bimapper.deploy.sequence import load_sequence
    from bimapper.engine.data import make_dataset, scene_lengths
    from bimapper.engine.predict import Predictor
    from bimapper.rigs import load_rig

    cfg = load_config("tiny-cpu", [*tiny_overrides, "model.temporal.enabled=true"])
    torch.manual_seed(0)
    predictor = Predictor(build_model(cfg), cfg, load_rig(cfg.data.rig))
    ds = make_dataset(cfg, "val")
    n = scene_lengths(cfg, "val")[0]
    entries = write_drive(tmp_path, cfg, ds, n)
    rig = load_rig(tmp_path / "car.json")
    scene = [p.probs for _, p in predictor.stream_scene("val", 0)]
    drive = [p.probs for _, p in predictor.stream_drive(load_sequence(tmp_path / "drive.json"))]
    assert len(drive) == n == 2
    for a, b in zip(scene, drive, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-7)  # the same maps: images, calibration, poses, memory
    alone = predictor.predict([ds[1]["images"][i].permute(1, 2, 0).numpy() for i in range(len(rig))], rig).probs
    assert np.abs(drive[1] - alone).max() > 1e-5  # frame 1 saw frame 0 through the memory (untrained: small)
    entries[1]["global_T_ego"][0][3] += 100.0  # the ego "moved" 100 m in half a second: restart
    (tmp_path / "drive.json").write_text(json.dumps({"calibration": "car.json", "frames": entries}))
    jumped = [p.probs for _, p in predictor.stream_drive(load_sequence(tmp_path / "drive.json"))]
    np.testing.assert_allclose(jumped[1], alone, atol=1e-7)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["frames"][1].update(timestamp=0.0), r"frames\[1\]\.timestamp: 0\.0 is not after"),
        (lambda d: d["frames"][0]["images"].pop(), r"frames\[0\]\.images: \d files for \d cameras"),
        (lambda d: d["frames"][0]["images"].__setitem__(0, "gone.png"), r"no such file: .*gone\.png"),
        (lambda d: d["frames"][1]["global_T_ego"][0].__setitem__(0, 2.0), r"frames\[1\]\.global_T_ego: .*rigid"),
        (lambda d: d["frames"][1].update(global_T_ego=[[1, 0], [0, 1]]), r"expected a 4 x 4 matrix, got shape"),
        (lambda d: d["frames"][0].pop("timestamp"), r"a timestamp on every frame or on none"),
        (lambda d: d["frames"][0].update(pose=1), r"frames\[0\]: unknown key\(s\) \['pose'\]"),
    ],
    ids=["time-order", "camera-count", "missing-image", "not-rigid", "pose-shape", "some-timestamps", "unknown-key"],
)
def test_a_bad_drive_file_is_an_error_naming_the_frame_and_key(tiny_overrides, tmp_path, edit, message):
    import json

    from bimapper.deploy.sequence import load_sequence
    from bimapper.engine.data import make_dataset

    cfg = load_config("tiny-cpu", tiny_overrides)
    entries = write_drive(tmp_path, cfg, make_dataset(cfg, "val"), 2)
    data = {"calibration": "car.json", "frames": entries}
    edit(data)
    (tmp_path / "drive.json").write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=message):
        load_sequence(tmp_path / "drive.json")

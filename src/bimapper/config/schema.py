"""The typed configuration tree. Defaults are the paper / nuScenes configuration (SPEC sections 2, 4).

Each section is a dataclass, so every key of every YAML file (the shipped ones under
``bimapper/configs/`` and a user's own) is declared in one place.
docs/config.md explains the keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from bimapper.data.classes import CLASS_SETS
from bimapper.errors import ConfigError
from bimapper.geometry import BEVGrid, CameraPlaneGrid

__all__ = [
    "AMLConfig",
    "Cam2BEVConfig",
    "ASLConfig",
    "RealismConfig",
    "TemporalConfig",
    "AugmentConfig",
    "CamPlaneConfig",
    "Config",
    "DataConfig",
    "DecoderConfig",
    "EncoderConfig",
    "FusionConfig",
    "GTConfig",
    "GVConfig",
    "GridConfig",
    "LVConfig",
    "LossConfig",
    "ModelConfig",
    "NuScenesConfig",
    "RigRandomizationConfig",
    "SyntheticConfig",
    "TrainConfig",
]


@dataclass
class GridConfig:
    """The output BEV grid: ``(min, max, res)`` in metres along ego x (columns) and y (rows)."""

    xbound: tuple[float, float, float] = (-30.0, 30.0, 0.15)
    ybound: tuple[float, float, float] = (-15.0, 15.0, 0.15)

    def build(self) -> BEVGrid:
        return BEVGrid(self.xbound, self.ybound)

    def validate(self, key: str) -> None:
        try:
            grid = self.build()
        except ConfigError as exc:  # the message starts with the field name (xbound / ybound)
            raise ConfigError(f"{key}.{exc}") from None
        grid.check_divisible(8, f"{key} (output grid, model strides)")


@dataclass
class CamPlaneConfig:
    """The LV camera plane ``y_c = height``; x_c along rows, z_c along columns (metres). ``surface:
    ground`` puts the LV grid on the road in each camera's ground frame instead (docs/ROBUSTNESS.md;
    ``height`` unused), for the ASL targets and the LV stream alike."""

    surface: Literal["camera", "ground"] = "camera"
    height: float = 1.0
    xbound: tuple[float, float] = (-5.0, 5.0)
    zbound: tuple[float, float] = (3.0, 29.0)
    ipm_shape: tuple[int, int] = (128, 352)  # (Xc, Zc) cells of the IPM image fed to the LV encoder
    asl_shape: tuple[int, int] = (32, 88)  # (Xc, Zc) cells of the ASL / LV feature grid

    def ipm_grid(self) -> CameraPlaneGrid:
        return CameraPlaneGrid(self.height, self.xbound, self.zbound, self.ipm_shape, self.surface)

    def asl_grid(self) -> CameraPlaneGrid:
        return CameraPlaneGrid(self.height, self.xbound, self.zbound, self.asl_shape, self.surface)

    def validate(self, key: str) -> None:
        try:
            self.ipm_grid()
            self.asl_grid()
        except ConfigError as exc:
            raise ConfigError(f"{key}: {exc}") from None
        for name, (xs, zs) in (("ipm_shape", self.ipm_shape), ("asl_shape", self.asl_shape)):
            if xs < 1 or zs < 1:
                raise ConfigError(f"{key}.{name}: cell counts must be positive, got {(xs, zs)}")


@dataclass
class AugmentConfig:
    """Geometry-consistent augmentation of the listed splits (``bimapper.data.augment``,
    docs/ROBUSTNESS.md): every sample's images resized by one factor drawn from ``image_scale`` and
    cropped / padded back (K updated), and the ego frame rotated by an angle drawn from
    ``bev_rotation_deg`` (extrinsics, pose and map targets together). Off by default."""

    enabled: bool = False
    splits: tuple[str, ...] = ("train",)
    image_scale: tuple[float, float] = (1.0, 1.0)
    bev_rotation_deg: tuple[float, float] = (0.0, 0.0)

    def validate(self, key: str) -> None:
        lo, hi = self.image_scale
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.25 <= lo <= hi <= 4.0):
            raise ConfigError(f"{key}.image_scale: expected [low, high] with 0.25 <= low <= high <= 4, got {[lo, hi]}")
        rlo, rhi = self.bev_rotation_deg
        if not (math.isfinite(rlo) and math.isfinite(rhi) and -180.0 <= rlo <= rhi <= 180.0):
            raise ConfigError(f"{key}.bev_rotation_deg: expected [low, high] within [-180, 180], got {[rlo, rhi]}")
        if not set(self.splits) <= {"train", "val", "test"}:
            raise ConfigError(f"{key}.splits: train / val / test, got {list(self.splits)}")


@dataclass
class RigRandomizationConfig:
    """Per-scene rig randomisation of the synthetic world (docs/ROBUSTNESS.md): each scene's rig is
    ``data.rig`` changed by values drawn uniformly from these ``[low, high]`` ranges (every camera
    raised by ``height_m``, tilted down by ``pitch_deg``, rolled by ``roll_deg``, side cameras turned
    ``side_yaw_deg`` towards their side, focal lengths times ``focal_scale``, cameras moved
    ``forward_m`` forward and ``lateral_m`` outward), before the calibration jitter. The samples carry
    the drawn calibration, so images, calibration and ground truth agree. Only the ``splits`` listed
    are randomised (default train: the held-out towns keep ``data.rig``)."""

    enabled: bool = False
    splits: tuple[str, ...] = ("train",)
    height_m: tuple[float, float] = (-0.3, 0.5)
    pitch_deg: tuple[float, float] = (-3.0, 4.0)
    roll_deg: tuple[float, float] = (-1.0, 1.0)
    side_yaw_deg: tuple[float, float] = (-10.0, 10.0)
    focal_scale: tuple[float, float] = (0.8, 1.25)
    forward_m: tuple[float, float] = (-0.5, 0.8)
    lateral_m: tuple[float, float] = (-0.1, 0.15)

    RANGES = ("height_m", "pitch_deg", "roll_deg", "side_yaw_deg", "focal_scale", "forward_m", "lateral_m")

    def ranges(self) -> tuple[tuple[str, float, float], ...]:
        """``(name, low, high)`` of every range (hashable: it keys the scene cache)."""
        return tuple((n, float(getattr(self, n)[0]), float(getattr(self, n)[1])) for n in self.RANGES)

    def validate(self, key: str) -> None:
        for name, low, high in self.ranges():
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise ConfigError(f"{key}.{name}: expected finite [low, high] with low <= high, got {[low, high]}")
        if not set(self.splits) <= {"train", "val", "test"}:
            raise ConfigError(f"{key}.splits: train / val / test, got {list(self.splits)}")
        if self.focal_scale[0] <= 0:
            raise ConfigError(f"{key}.focal_scale: must be positive, got {list(self.focal_scale)}")
        if max(abs(v) for v in self.pitch_deg + self.roll_deg) > 30 or max(abs(v) for v in self.side_yaw_deg) > 45:
            raise ConfigError(f"{key}: pitch / roll within +-30 deg and side_yaw within +-45 deg")


@dataclass
class RealismConfig:
    """What real roads have and the flat synthetic world lacks (docs/synthetic.md, "The realistic world"),
    each a switch; all off is today's world (its caches and records stay valid); preset
    ``synthetic-real`` turns every one on.

    ``terrain``: a smooth height field per town (grades up to ``max_grade``, crests and sags, roads
    crowned with ``crossfall`` to each side, junctions blended); rays meet it exactly, objects stand
    on it, the ego body follows it (pitch and roll in ``ego_pose``). ``shadows``: boxes cast shadows
    from the scene's sun on the ground and on each other. ``surface``: faded and partly missing
    paint, patched asphalt, tyre marks, manhole covers, wet patches. ``weather``: per scene clear,
    overcast, rain, dusk or night (street lights, headlights, sensor noise). ``traffic``:
    ``traffic_factor`` times the vehicles and pedestrians on and near the crossings. ``dynamics``:
    a varying speed with body pitch under braking / acceleration (``max_pitch_deg``) and roll in turns.
    """

    terrain: bool = False
    shadows: bool = False
    surface: bool = False
    weather: bool = False
    traffic: bool = False
    dynamics: bool = False
    max_grade: float = 0.08
    crossfall: float = 0.02
    traffic_factor: float = 2.5
    max_pitch_deg: float = 1.5

    SWITCHES = ("terrain", "shadows", "surface", "weather", "traffic", "dynamics")

    def any(self) -> bool:
        return any(getattr(self, k) for k in self.SWITCHES)

    def settings(self) -> dict:
        """What changes a rendered sample (recorded in the render cache when any switch is on)."""
        return {
            k: getattr(self, k) for k in (*self.SWITCHES, "max_grade", "crossfall", "traffic_factor", "max_pitch_deg")
        }

    def validate(self, key: str) -> None:
        if not 0 <= self.max_grade <= 0.2 or not 0 <= self.crossfall <= 0.06:
            raise ConfigError(
                f"{key}: max_grade within [0, 0.2] and crossfall within [0, 0.06], got "
                f"{self.max_grade} and {self.crossfall}"
            )
        if not 1 <= self.traffic_factor <= 5 or not 0 <= self.max_pitch_deg <= 5:
            raise ConfigError(
                f"{key}: traffic_factor within [1, 5] and max_pitch_deg within [0, 5], got "
                f"{self.traffic_factor} and {self.max_pitch_deg}"
            )


@dataclass
class SyntheticConfig:
    """The synthetic world (docs/synthetic.md): splits by town, scenes of ``frames`` keyframes at 2 Hz."""

    towns: dict[str, int] = field(default_factory=lambda: {"train": 8, "val": 2, "test": 2})
    scenes: dict[str, int] = field(default_factory=lambda: {"train": 32, "val": 8, "test": 8})
    frames: int = 40
    calibration_jitter: bool = True  # per-scene height / rotation / focal jitter, reported in the calibration
    body_motion: bool = True  # per-frame body pitch / roll, recorded in the ego pose only
    supersample: int = 1  # rays per pixel per axis (textures are mip-mapped either way)
    ipm_size_hw: tuple[int, int] | None = None  # also render higher-resolution IPM source images
    cache: str | None = None  # a folder written by `bimapper synth`; samples are read from it when present
    rig_randomization: RigRandomizationConfig = field(default_factory=RigRandomizationConfig)
    realism: RealismConfig = field(default_factory=RealismConfig)

    def validate(self, key: str) -> None:
        for name in ("towns", "scenes"):
            bad = {k: v for k, v in getattr(self, name).items() if k not in ("train", "val", "test") or v < 1}
            if bad:
                raise ConfigError(f"{key}.{name}: splits are train / val / test with counts >= 1, got {bad}")
        if self.frames < 1 or self.supersample < 1:
            raise ConfigError(f"{key}: frames and supersample must be >= 1")


@dataclass
class NuScenesConfig:
    """nuScenes through the devkit (docs/nuscenes.md): version folder and the devkit split of each split."""

    version: str = "v1.0-trainval"
    splits: dict[str, str] = field(default_factory=lambda: {"train": "train", "val": "val", "test": "val"})
    ipm_size_hw: tuple[int, int] | None = None  # also load higher-resolution IPM source images (e.g. 450 x 800)
    check_files: bool = True  # at start-up, check that every camera image of the split exists
    # invalid road_segment / lane map polygons: skipped as HDMapNet (devkit explorer) skips them, or repaired
    invalid_polygons: Literal["skip", "repair"] = "skip"

    def validate(self, key: str) -> None:
        known = ("train", "val", "test", "mini_train", "mini_val", "train_detect", "train_track")
        bad = {k: v for k, v in self.splits.items() if k not in ("train", "val", "test") or v not in known}
        if bad:
            raise ConfigError(
                f"{key}.splits: keys are train / val / test, values devkit splits ({', '.join(known)}); got {bad}"
            )


@dataclass
class Cam2BEVConfig:
    """Cam2BEV 1_FRLR (docs/cam2bev.md): the label folder; occluded cells are ignored through the valid
    mask with ``data.classes: cam2bev``, or a 4th class with ``cam2bev-occluded``."""

    labels: Literal["bev+occlusion", "bev"] = "bev+occlusion"


@dataclass
class DataConfig:
    """Which dataset, rig and label set; the model input image size."""

    dataset: Literal["synthetic", "nuscenes", "cam2bev"] = "synthetic"
    root: str | None = None  # dataset folder (nuScenes dataroot, Cam2BEV root); unused for synthetic
    rig: str = "nuscenes-n015"  # a bundled rig name or a rig JSON path (docs/rigs.md)
    classes: str = "nuscenes-map"  # a class set of bimapper.data.classes
    image_size_hw: tuple[int, int] = (128, 352)  # model input (H, W); K is rescaled to it
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)
    nuscenes: NuScenesConfig = field(default_factory=NuScenesConfig)
    cam2bev: Cam2BEVConfig = field(default_factory=Cam2BEVConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    def validate(self, key: str) -> None:
        if self.classes not in CLASS_SETS:
            raise ConfigError(f"{key}.classes: unknown class set '{self.classes}'; known: {', '.join(CLASS_SETS)}")
        if min(self.image_size_hw) < 1:
            raise ConfigError(f"{key}.image_size_hw: expected positive (H, W), got {self.image_size_hw}")


@dataclass
class EncoderConfig:
    """Image encoder of one stream (timm, ``features_only``)."""

    name: str = "efficientnet_b0"
    pretrained: bool = False  # ImageNet weights: from weights_path, else the timm / Hugging Face cache
    weights_path: str | None = None  # a local timm state dict (.pth / .safetensors) for pretrained
    drop_path_rate: float = 0.2  # stochastic depth in the trunk (the released code's EfficientNet-B0: 0.2)

    def validate(self, key: str) -> None:
        if not 0 <= self.drop_path_rate < 1:
            raise ConfigError(f"{key}.drop_path_rate: must be in [0, 1), got {self.drop_path_rate}")


@dataclass
class LSSConfig:
    """Lift-Splat-Shoot view transform (Philion & Fidler 2020)."""

    dbound: tuple[float, float, float] = (4.0, 45.0, 1.0)  # depth bins: arange(start, stop, step) metres
    zbound: tuple[float, float] = (-10.0, 10.0)  # ego z kept in the one height bin (LSS: [-10, 10])

    def validate(self, key: str) -> None:
        lo, hi, step = self.dbound
        if not (0 < lo < hi and step > 0) or self.zbound[0] >= self.zbound[1]:
            raise ConfigError(f"{key}: dbound needs 0 < start < stop and step > 0, zbound lo < hi")


@dataclass
class HDMapNetConfig:
    """HDMapNet's neural view transformer: per-camera MLP to a top-down map in the camera's frame."""

    x_bound: tuple[float, float] = (-15.0, 15.0)  # camera-frame lateral extent x_c of the top-down map, metres
    z_bound: tuple[float, float] = (0.0, 30.0)  # camera-frame forward extent z_c, metres

    def validate(self, key: str) -> None:
        if self.x_bound[0] >= self.x_bound[1] or self.z_bound[0] >= self.z_bound[1]:
            raise ConfigError(f"{key}: x_bound and z_bound must be increasing (lo, hi)")


@dataclass
class BEVFormerConfig:
    """Single-frame BEVFormer encoder (spatial cross-attention, no temporal self-attention)."""

    layers: int = 3
    heights: tuple[float, ...] = (-1.0, 0.0, 1.0, 2.0)  # ego z of each query's pillar of reference points
    points: int = 4  # sampling offsets per reference point and camera
    queries_stride: int = 4  # BEV queries on the grid coarsened by this (4: the GV grid)
    ffn_ratio: int = 2

    def validate(self, key: str) -> None:
        if self.layers < 1 or not self.heights or self.points < 1 or self.queries_stride < 2:
            raise ConfigError(f"{key}: layers, heights and points must be >= 1, queries_stride >= 2")


@dataclass
class GVConfig:
    """Global-view stream (the GV slot): Bi-Mapper's per-camera MLP (flattened 1/16 feature map -> GV
    grid = grid / 4) or a baseline view transform (``kind``; docs/MODEL.md)."""

    kind: str = "mlp"  # a registered GV stream (bimapper.models.streams.GV_STREAMS)
    hidden: int | None = None  # MLP hidden width (mlp, vpn, hdmapnet); None = the GV grid's cells (paper: 5000)
    second_relu: bool = False  # the released code's ReLU after the second layer (paper Eq. 2 has none)
    lss: LSSConfig = field(default_factory=LSSConfig)
    hdmapnet: HDMapNetConfig = field(default_factory=HDMapNetConfig)
    bevformer: BEVFormerConfig = field(default_factory=BEVFormerConfig)


@dataclass
class LVConfig:
    """Local-view stream: IPM onto each camera's plane, encoder, per-camera U-Net, merge to ego."""

    kind: str = "camplane"  # a registered LV stream (bimapper.models.streams.LV_STREAMS)
    ipm_sample_shape: tuple[int, int] | None = None  # sample IPM finer (paper: 400 x 800), then area-downsample
    unet_channels: int | None = 128  # width of the U-Net's 1/16 and 1/8 levels (released code: 128); None = C
    dropout: float = 0.5  # dropout after each of the U-Net's two 1/16 1x1 convs (released code: 0.5)
    merge: Literal["valid_max", "reference"] = "valid_max"  # reference: max including zeros (released code)

    def validate(self, key: str) -> None:
        if not 0 <= self.dropout < 1:
            raise ConfigError(f"{key}.dropout: must be in [0, 1), got {self.dropout}")


@dataclass
class ASLConfig:
    """Across-Space Loss head on the LV camera-plane features."""

    enabled: bool = True  # off: no ASL head, no re-injection, no camera-plane logits


@dataclass
class AMLConfig:
    """Asynchronous mutual learning between the streams' foreground/background heads."""

    mode: Literal["off", "lv_teacher", "gv_teacher", "synchronous", "asynchronous"] = "asynchronous"
    start_epoch: int = 5  # asynchronous: GV also teaches LV from this 0-based epoch
    loss: Literal["ce", "kl", "l2", "reference"] = "ce"
    lv_teacher: Literal["head", "asl"] = "head"  # asl: LV teacher = merged foreground ASL probability
    foreground: tuple[str, ...] | None = None  # class names; None = the class set's foreground

    def validate(self, key: str) -> None:
        if self.start_epoch < 0:
            raise ConfigError(f"{key}.start_epoch: must be >= 0, got {self.start_epoch}")


@dataclass
class FusionConfig:
    """How the two streams' ego features are combined before the BEV decoder."""

    mode: Literal["sum", "concat"] = "sum"
    gv_weight: float = 1.0
    lv_weight: float = 0.1


@dataclass
class DecoderConfig:
    """ResNet-18-style BEV decoder widths (stem + layers 1-3, then the up path)."""

    widths: tuple[int, int, int] = (64, 128, 256)
    up_channels: tuple[int, int] = (256, 128)


@dataclass
class TemporalConfig:
    """A BEV memory between the fused features and the decoder (docs/MODEL.md, "Temporal memory";
    issue 36): the previous frame's state warped into the current ego frame and fused by ``kind``
    (``convgru``: StreamMapNet's ConvGRU; ``concat``: BEVDet4D's concatenation). Trained in streaming
    order (each batch slot walks one scene frame by frame, the state carried and detached between
    steps); the state restarts at a scene change, a frame gap, a jump over ``max_jump_m`` or a time
    gap over ``max_gap_s`` between the samples' timestamps (``meta["timestamp"]``, seconds)."""

    enabled: bool = False
    kind: Literal["convgru", "concat"] = "convgru"
    max_jump_m: float = 15.0
    max_gap_s: float = 1.5  # three nuScenes keyframes (2 Hz): a longer gap is a dropped stream
    # training clips of this many consecutive frames per slot, back-propagated through (truncated BPTT:
    # the state is detached only between clips); 1 = StreamMapNet's one-frame gradients
    clip: int = 1
    # training: each scene cut into this many sub-sequences of near-equal length, dealt to the batch
    # slots in random order (StreamPETR-style samplers' seq_split_num: a stretch of batches sees more
    # scenes; the state restarts where a run does not follow the slot's last frame); 1 = whole
    # scenes. Also orders a train.stream_order model.
    seq_split: int = 1
    # the decoder reads x + W_o state (W_o a zero-initialised 1 x 1 conv: the model starts as its
    # single-frame self) instead of the state (StreamMapNet)
    residual: bool = False

    def validate(self, key: str) -> None:
        if not self.max_jump_m > 0:
            raise ConfigError(f"{key}.max_jump_m: must be positive, got {self.max_jump_m}")
        if not self.max_gap_s > 0:
            raise ConfigError(f"{key}.max_gap_s: must be positive, got {self.max_gap_s}")
        if self.clip < 1:
            raise ConfigError(f"{key}.clip: frames per training clip, at least 1, got {self.clip}")
        if self.seq_split < 1:
            raise ConfigError(f"{key}.seq_split: sub-sequences per training scene, at least 1, got {self.seq_split}")


@dataclass
class VectorHeadConfig:
    """HDMapNet's instance-embedding and direction heads on the BEV decoder (docs/MODEL.md, "Vector
    maps"; issue 37): each an up path of its own from the decoder's trunk, as HDMapNet's BEV encoder.
    Defaults are HDMapNet's published values (embedding 16, discriminative margins 0.5 / 3.0, 36
    direction bins, DBSCAN eps 1.5 with 50 samples); the loss weights are in ``loss``."""

    enabled: bool = False
    embedding_dim: int = 16
    direction_bins: int = 36  # bins of 360 / bins degrees; the head has bins + 1 channels (0: no line)
    delta_v: float = 0.5  # pull: embeddings within delta_v of their instance mean cost nothing
    delta_d: float = 3.0  # push: instance means 2 * delta_d apart cost nothing
    cluster_eps: float = 1.5  # DBSCAN radius in embedding space (post-processing)
    cluster_min_samples: int = 50  # DBSCAN core-point count, in full-grid pixels

    def validate(self, key: str) -> None:
        if self.embedding_dim < 1 or self.direction_bins < 4 or self.direction_bins % 2:
            raise ConfigError(
                f"{key}: embedding_dim >= 1 and an even direction_bins >= 4 expected, "
                f"got {self.embedding_dim} / {self.direction_bins}"
            )
        if not (0 < self.delta_v < self.delta_d) or self.cluster_eps <= 0 or self.cluster_min_samples < 1:
            raise ConfigError(
                f"{key}: 0 < delta_v < delta_d, cluster_eps > 0 and cluster_min_samples >= 1 expected, got "
                f"{self.delta_v} / {self.delta_d} / {self.cluster_eps} / {self.cluster_min_samples}"
            )


@dataclass
class ModelConfig:
    """The network. ``name`` picks a registered model (``bimapper``, ``gv_only``, ``lv_only``)."""

    name: str = "bimapper"
    channels: int = 64  # feature width C of both streams
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    gv: GVConfig = field(default_factory=GVConfig)
    lv: LVConfig = field(default_factory=LVConfig)
    asl: ASLConfig = field(default_factory=ASLConfig)
    aml: AMLConfig = field(default_factory=AMLConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    decoder: DecoderConfig = field(default_factory=DecoderConfig)
    temporal: TemporalConfig = field(default_factory=TemporalConfig)
    vector: VectorHeadConfig = field(default_factory=VectorHeadConfig)


@dataclass
class LossConfig:
    """Loss terms and weights (SPEC section 5)."""

    bev_pos_weight: float = 2.13  # BCE pos_weight on every BEV channel
    bev_class_pos_weight: dict[str, float] = field(default_factory=dict)  # per-class overrides, by class name
    asl_type: Literal["ce", "bce"] = "ce"  # bce: the released code's form
    asl_weight: float = 1.0
    aml_weight: float = 0.1
    # HDMapNet's instance and direction losses (model.vector.enabled; HDMapNet's scales 1 / 1 / 0.2)
    embed_var_weight: float = 1.0
    embed_dist_weight: float = 1.0
    embed_reg_weight: float = 0.001  # the discriminative loss's pull of instance means to the origin
    direction_weight: float = 0.2


@dataclass
class GTConfig:
    """Map ground truth (SPEC section 3, docs/ground_truth.md)."""

    line_width: int = 5  # OpenCV polyline thickness in BEV pixels (paints line_width + 2 px)
    camplane_supersample: int = 4  # plane samples per cell along each axis for the soft targets
    asl_gt: Literal["map", "reference"] = "map"  # reference: the released code's (buggy) plane targets
    cache: str | None = None  # folder of the per-sample GT cache (`bimapper prepare-gt`); None = compute

    def validate(self, key: str) -> None:
        if self.line_width < 1 or self.camplane_supersample < 1:
            raise ConfigError(f"{key}: line_width and camplane_supersample must be >= 1")


ACCELERATORS = ("auto", "cpu", "gpu", "cuda", "mps")
PRECISIONS = ("auto", "32-true", "bf16-mixed", "16-mixed", "bf16-true", "64-true")  # Lightning's names


@dataclass
class TrainConfig:
    """Training recipe (SPEC section 5; paper defaults) and the engine's settings."""

    epochs: int = 30
    batch_size: int = 4  # global: DDP divides it over the processes
    lr: float = 1e-3
    weight_decay: float = 1e-7
    milestones: tuple[int, ...] = (10,)  # epochs at which the LR is multiplied by gamma
    gamma: float = 0.1
    grad_clip: float = 35.0
    num_workers: int = 2
    samples_per_epoch: int | None = None  # train samples drawn per epoch (None = the whole split)
    val_samples: int | None = None  # first N validation samples (None = all)
    accelerator: str = "auto"
    devices: int = 1
    num_nodes: int = 1
    precision: str = "auto"  # auto: bf16-mixed on GPU, 32-true on CPU
    log_every_n_steps: int = 10
    sync_batchnorm: bool = False  # multi-GPU: BatchNorm statistics over all GPUs' samples (docs/training.md)
    channels_last: bool = True  # NHWC layout for the convolutions (oneDNN on CPU, tensor cores on GPU)
    keep_checkpoints: str = "all"  # last.ckpt after every epoch, plus all: one per epoch; best: best.ckpt (val mIoU)
    compile: bool = False  # torch.compile the forward + losses of the training step (engine/speed.py)
    threads: int | None = None  # intra-op CPU threads of the training process (None: torch's default)
    # a single-frame model trained in the streaming order a temporal model uses (each batch slot walks
    # a scene frame by frame): the control that separates what the memory does from what the order does
    stream_order: bool = False
    # start from a trained checkpoint's model weights (a fresh run: its optimiser, epoch and RNG are not
    # taken); weights the checkpoint lacks (a new module, e.g. model.temporal's memory) keep their
    # initialisation. In an experiment file ``variant:NAME`` names another variant's run of the same seed.
    init_from: str | None = None
    # submodules of the model (names as in ``model.named_modules()``, e.g. ``gv``, ``lv``, ``merge``)
    # kept fixed: no gradient, BatchNorm statistics frozen (eval mode) throughout training
    freeze: tuple[str, ...] = ()

    def validate(self, key: str) -> None:
        if self.init_from is not None and not str(self.init_from).strip():
            raise ConfigError(f"{key}.init_from: a checkpoint file or null, got an empty string")
        if any(not isinstance(f, str) or not f.strip() for f in self.freeze):
            raise ConfigError(f"{key}.freeze: submodule names of the model, got {list(self.freeze)}")
        if self.threads is not None and self.threads < 1:
            raise ConfigError(f"{key}.threads: must be >= 1 or null (torch's default), got {self.threads}")
        if self.keep_checkpoints not in ("all", "last", "best"):
            raise ConfigError(
                f"{key}.keep_checkpoints: expected 'all', 'last' or 'best', got {self.keep_checkpoints!r}"
            )
        for name in ("epochs", "batch_size", "devices", "num_nodes", "log_every_n_steps"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{key}.{name}: must be >= 1, got {getattr(self, name)}")
        for name in ("samples_per_epoch", "val_samples"):
            if getattr(self, name) is not None and getattr(self, name) < 1:
                raise ConfigError(f"{key}.{name}: must be >= 1 or null (all samples), got {getattr(self, name)}")
        if self.num_workers < 0:
            raise ConfigError(f"{key}.num_workers: must be >= 0, got {self.num_workers}")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ConfigError(f"{key}.lr: must be a finite number > 0, got {self.lr}")
        if not (math.isfinite(self.gamma) and self.gamma > 0):
            raise ConfigError(f"{key}.gamma: must be a finite number > 0, got {self.gamma}")
        for name in ("weight_decay", "grad_clip"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ConfigError(f"{key}.{name}: must be a finite number >= 0, got {getattr(self, name)}")
        if self.accelerator not in ACCELERATORS:
            raise ConfigError(f"{key}.accelerator: expected one of {', '.join(ACCELERATORS)}, got {self.accelerator!r}")
        if self.precision not in PRECISIONS:
            raise ConfigError(f"{key}.precision: expected one of {', '.join(PRECISIONS)}, got {self.precision!r}")
        if self.batch_size % (self.devices * self.num_nodes):
            raise ConfigError(f"{key}.batch_size: {self.batch_size} is not divisible by devices x nodes")


@dataclass
class Config:
    """The root of the tree: one experiment."""

    def validate(self, key: str) -> None:
        if not 0 <= self.seed < 2**32:  # numpy's seed range
            raise ConfigError(f"seed: must be in [0, 2**32), got {self.seed}")
        if self.camplane.surface == "ground" and self.gt.asl_gt == "reference":
            raise ConfigError(
                "gt.asl_gt: 'reference' reproduces the released code's camera-plane targets; "
                "camplane.surface 'ground' needs 'map'"
            )

    name: str = "default"
    seed: int = 0
    data: DataConfig = field(default_factory=DataConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    camplane: CamPlaneConfig = field(default_factory=CamPlaneConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    gt: GTConfig = field(default_factory=GTConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

"""A batch of random images and targets with a config's real shapes and rig calibration.

For benchmarks and shape tests of models and losses (not a dataset: nothing in it is learnable).
"""

from __future__ import annotations

import torch

from bimapper.config import Config
from bimapper.data.batch import collate
from bimapper.data.classes import get_class_set
from bimapper.rigs import load_rig

__all__ = ["random_batch"]


def random_batch(cfg: Config, batch_size: int = 1, seed: int = 0, targets: bool = True) -> dict:
    """``batch_size`` samples: uint8 noise images at ``data.image_size_hw``, the rig's K (resized) and
    extrinsics, identity poses, and (with ``targets``) random one-hot BEV and soft camera-plane GT."""
    gen = torch.Generator().manual_seed(seed)
    rig = load_rig(cfg.data.rig).resized(cfg.data.image_size_hw)
    n, (h, w) = len(rig), cfg.data.image_size_hw
    k = get_class_set(cfg.data.classes).num_classes
    grid, plane = cfg.grid.build(), cfg.camplane.asl_grid()
    samples = []
    for i in range(batch_size):
        s = {
            "images": torch.randint(0, 256, (n, 3, h, w), dtype=torch.uint8, generator=gen),
            "intrinsics": rig.intrinsics(),
            "ego_T_cam": rig.ego_T_cam(),
            "ego_pose": torch.eye(4),
            "meta": {
                "sample_token": f"random-{seed}-{i}",
                "map_id": "random",
                "camera_names": list(rig.camera_names),
                "dataset": "random",
            },
        }
        if targets:
            labels = torch.randint(0, k, grid.shape, generator=gen)
            s["bev_gt"] = torch.nn.functional.one_hot(labels, k).permute(2, 0, 1).float()
            s["bev_valid"] = torch.ones(grid.shape, dtype=torch.bool)
            s["camplane_gt"] = torch.rand(n, k, *plane.shape, generator=gen).softmax(dim=1)
            s["camplane_valid"] = torch.ones(n, *plane.shape, dtype=torch.bool)
        samples.append(s)
    return collate(samples)

"""A user's recorded drive (``bimapper predict --sequence``) written from a synthetic scene."""


def write_drive(folder, cfg, ds, frames) -> list[dict]:
    """The first ``frames`` samples of ``ds`` (one scene) as a user's drive: its calibration as a rig
    file, PNG files and a sequence JSON."""
    import json

    import cv2

    from bimapper.rigs import load_rig

    sample, rig = ds[0], load_rig(cfg.data.rig)
    cameras = [
        {"name": name, "intrinsics": k.tolist(), "translation": t[:3, 3].tolist(), "ego_R_cam": t[:3, :3].tolist()}
        for name, k, t in zip(
            rig.camera_names, sample["intrinsics"].double(), sample["ego_T_cam"].double(), strict=True
        )
    ]
    calib = {"name": "car", "image_size_hw": list(cfg.data.image_size_hw), "cameras": cameras}
    (folder / "car.json").write_text(json.dumps(calib))
    entries = []
    for k in range(frames):
        sample = ds[k]
        names = []
        for name, chw in zip(rig.camera_names, sample["images"], strict=True):
            names.append(f"{k:03d}/{name}.png")
            (folder / names[-1]).parent.mkdir(exist_ok=True)
            cv2.imwrite(str(folder / names[-1]), cv2.cvtColor(chw.permute(1, 2, 0).numpy(), cv2.COLOR_RGB2BGR))
        pose = sample["ego_pose"].tolist()
        entries.append({"images": names, "global_T_ego": pose, "timestamp": sample["meta"]["timestamp"]})
    (folder / "drive.json").write_text(json.dumps({"calibration": "car.json", "frames": entries}))
    return entries

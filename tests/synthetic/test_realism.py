"""The realistic synthetic world: terrain met exactly, cast shadows, the ego on the road, braking pitch,
weather, traffic, worn paint, and the switches in the cache settings (the flat world unchanged)."""

import math

import numpy as np
import pytest
import shapely
import torch
from shapely.geometry import Polygon

from bimapper.config import load_config
from bimapper.errors import ConfigError
from bimapper.geometry import apply_transform, invert_transform, project
from bimapper.rigs import Rig, load_rig
from bimapper.synthetic.cache_info import check_cache, render_settings
from bimapper.synthetic.dataset import _realism, cached_world, render_sample, scene_of
from bimapper.synthetic.lighting import Lighting
from bimapper.synthetic.render import RenderConfig, Renderer, _box_corners
from bimapper.synthetic.scene import SceneConfig, make_scene
from bimapper.synthetic.shadows import ShadowMap
from bimapper.synthetic.terrain import Terrain, terrain_pose
from bimapper.synthetic.town import Box3D, flat_town, generate_town, seed_for
from bimapper.synthetic.world import World

SLOPE = 0.08


def _grade(x, y):
    return SLOPE * x


def _paint_mask(img: np.ndarray) -> np.ndarray:
    img = img.astype(float)
    return (img.min(axis=2) > 150) & (np.abs(img[..., 0] - img[..., 2]) < 15)


def test_terrain_heights_and_slopes_are_the_bilinear_patch_of_their_cell():
    heights = np.array([[0, 1, 2], [3, 5, 7], [6, 9, 12]], np.float32)  # rows y = 0, 2, 4; columns x = 0, 2, 4
    terrain = Terrain(0.0, 0.0, 2.0, heights)
    x = np.array([1.0, 3.0, 4.0, 10.0, -5.0, 3.0])
    y = np.array([1.0, 1.0, 1.0, 1.0, -5.0, 3.0])
    h, hx, hy = terrain.sample(x, y)
    # (1, 1): corners 0, 1, 3, 5 at the centre; (3, 1): 1, 2, 5, 7; x = 4 and beyond: the last cell, fx = 1;
    # below the grid: the corner height; (3, 3): corners 5, 7, 9, 12
    np.testing.assert_allclose(h, [2.25, 3.75, 4.5, 4.5, 0.0, 8.25])
    np.testing.assert_allclose(hx[[0, 1, 2, 5]], [0.75, 0.75, 0.75, 1.25])
    np.testing.assert_allclose(hy[[0, 1, 2, 5]], [1.75, 2.25, 2.5, 2.25])
    assert terrain.sample(x.reshape(2, 3), y.reshape(2, 3))[0].shape == (2, 3)


def test_terrain_intersection_is_exact_on_a_plane_and_within_a_tenth_of_a_millimetre_on_hills():
    plane = Terrain.from_function(_grade, (-600, 600, -600, 600), 1.0)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(5000, 3))
    d[:, 2] = -np.abs(d[:, 2]) * 0.3 + 0.05
    o = np.array([0.0, 0.0, 1.6])
    t, hit = plane.intersect(o, d)
    closing = SLOPE * d[:, 0] - d[:, 2]  # o_z + t d_z = 0.08 (t d_x)  ->  t = o_z / (0.08 d_x - d_z)
    exact = np.where(closing > 0, o[2] / np.where(closing > 0, closing, 1), np.inf)
    reach = (closing > 0) & (exact * np.hypot(d[:, 0], d[:, 1]) < 250) & (exact < 290)
    assert reach.sum() > 3000 and hit[reach].all()
    assert np.abs(t[reach] - exact[reach]).max() < 2e-3  # in units of d: a tenth of a millimetre in height
    hills = Terrain.from_function(
        lambda x, y: 0.06 * x + 0.6 * np.sin(y / 20) + 0.4 * np.cos(x / 35), (-600, 600, -600, 600), 1.0
    )
    t, hit = hills.intersect(o, d)
    p = o + t[hit, None] * d[hit]
    assert hit.mean() > 0.5 and np.abs(p[:, 2] - hills.height(p[:, 0], p[:, 1])).max() < 1e-3
    # the first hit: nothing of the ray lies below the surface before it
    k = np.flatnonzero(hit)[:200]
    for s in np.linspace(0.05, 0.95, 10):
        q = o + (s * t[k])[:, None] * d[k]
        assert (q[:, 2] >= hills.height(q[:, 0], q[:, 1]) - 1e-6).all()


def test_a_marking_on_a_slope_lands_on_the_pixels_its_3d_corners_project_to():
    rig = load_rig("nuscenes-n015").resized((128, 352))
    cam = rig.cameras[1]  # CAM_FRONT
    square = Polygon([(11, -1.0), (13, -1.0), (13, 1.0), (11, 1.0)])
    town = flat_town("slope", white=[square])
    world = World(town, terrain=Terrain.from_function(_grade, (-100, 100, -100, 100), 1.0))
    cfg = RenderConfig(noise_std=0.0, levels=((0.02, 16.0),))
    one = Rig(rig.name, rig.image_size_hw, (cam,))
    img = Renderer(town, cfg, world).render(np.eye(4), one, lighting=Lighting())["images"][0]
    paint = _paint_mask(img)
    rows, cols = np.nonzero(paint)
    corners = [(x, y) for x, y in list(square.exterior.coords)[:4]]

    def quad(z_of):
        pts = torch.tensor([[x, y, z_of(x)] for x, y in corners], dtype=torch.float64)
        pix, valid = project(
            apply_transform(invert_transform(torch.from_numpy(cam.ego_T_cam)), pts), torch.from_numpy(cam.intrinsics)
        )
        assert valid.all()
        return Polygon(pix.numpy())

    on_slope, on_plane = quad(lambda x: SLOPE * x), quad(lambda x: 0.0)
    painted = shapely.points(np.stack([cols, rows], -1).astype(float))
    assert len(rows) > 20
    assert shapely.distance(on_slope, painted).max() <= 1.0  # every painted pixel on the sloped square
    hh, ww = np.mgrid[0:128, 0:352]
    inner = shapely.contains_xy(on_slope.buffer(-1.0), ww.ravel(), hh.ravel()).reshape(hh.shape)
    assert inner.sum() > 4 and paint[inner].all()
    # where flat-ground geometry would put it: rows far below (0.96 m of rise at 12 m)
    assert on_plane.centroid.y - on_slope.centroid.y > 10
    assert not shapely.intersects(on_plane.buffer(-1.0), on_slope)


def test_a_point_behind_a_box_from_the_sun_is_darker():
    el = math.radians(35)
    sun = (0.0, -math.cos(el), math.sin(el))  # from the right (-y), so shadows fall to the left (+y)
    box = Box3D("building", 12.0, 0.0, 0.0, 2.0, 2.0, 3.0, colour=(150, 150, 150))
    shadow = ShadowMap(_box_corners([box]), sun, (0, 0))
    behind, beside, far = np.array([[12.0, 2.5, 0.0]]), np.array([[12.0, -3.5, 0.0]]), np.array([[12.0, 6.0, 0.0]])
    # 2.5 m left of the box centre: the sun ray climbs 1.5 m * tan 35 = 1.05 m by the face at y = 1 (< 3 m)
    assert shadow.lit(behind)[0] == 0 and shadow.lit(beside)[0] == 1
    assert shadow.lit(far)[0] == 1  # 5 m beyond the face the ray is 3.5 m up: past the 3 m roof
    # rendered: the shadowed ground is darker than the lit ground, and only with shadows on
    rig = load_rig("nuscenes-n015").resized((128, 352))
    cam = rig.cameras[1]
    one = Rig(rig.name, rig.image_size_hw, (cam,))
    town = flat_town("shade", boxes=[box])
    light = Lighting(sun=sun)
    cfg = RenderConfig(noise_std=0.0)

    def grey_at(world, point):
        img = Renderer(town, cfg, world).render(np.eye(4), one, lighting=light)["images"][0].astype(float)
        pix, _ = project(
            apply_transform(
                invert_transform(torch.from_numpy(cam.ego_T_cam)), torch.tensor(point, dtype=torch.float64)
            ),
            torch.from_numpy(cam.intrinsics),
        )
        u, v = (int(round(c)) for c in pix[0].tolist())
        return img[v - 1 : v + 2, u - 1 : u + 2].mean()

    shaded, lit = World(town, shadows=True), World(town, shadows=False)
    assert grey_at(shaded, behind) < 0.8 * grey_at(shaded, beside)
    assert grey_at(lit, behind) == pytest.approx(grey_at(lit, beside), rel=0.02)


def test_the_ego_rests_on_the_terrain_and_follows_its_slope():
    town = generate_town(0, "train", 0)
    terrain = Terrain.from_function(
        lambda x, y: 0.05 * x - 0.03 * y + 0.5 * np.sin(x / 40), (-400, 800, -400, 800), 1.0
    )
    cfg = SceneConfig(frames=6, body_pitch_deg=0.0, body_roll_deg=0.0)
    scene = make_scene(town, 0, load_rig("nuscenes-n015"), 0, "train", 0, cfg, terrain=terrain)
    flat = make_scene(town, 0, load_rig("nuscenes-n015"), 0, "train", 0, cfg)
    for pose, level in zip(scene.poses, flat.poses, strict=True):
        x, y = pose[0, 3], pose[1, 3]
        h, hx, hy = (float(v[0]) for v in terrain.sample(np.array([x]), np.array([y])))
        assert (x, y) == pytest.approx((level[0, 3], level[1, 3]))  # the same route
        assert pose[2, 3] == pytest.approx(h, abs=1e-9)
        n = np.array([-hx, -hy, 1.0]) / math.sqrt(hx * hx + hy * hy + 1)
        assert abs(pose[:3, 0] @ n) < 1e-9 and abs(pose[:3, 1] @ n) < 1e-9  # x and y axes in the surface
        assert pose[:3, 2] @ n == pytest.approx(1.0)
        # the heading stays the route's, seen from above
        assert math.atan2(pose[1, 0], pose[0, 0]) == pytest.approx(math.atan2(level[1, 0], level[0, 0]), abs=1e-9)
    z, yaw, pitch, roll = terrain_pose(Terrain.from_function(_grade, (-50, 50, -50, 50), 1.0), 0.0, 0.0, 0.0)
    assert pitch == pytest.approx(-math.atan(SLOPE)) and roll == pytest.approx(0.0, abs=1e-12)  # uphill: nose up


def test_braking_pitches_the_nose_down_and_accelerating_lifts_it_within_the_limit():
    from bimapper.synthetic.scene import Dynamics

    town = generate_town(0, "train", 0)
    cfg = SceneConfig(frames=40, body_pitch_deg=0.0, body_roll_deg=0.0)
    scene = make_scene(town, 0, load_rig("nuscenes-n015"), 0, "train", 3, cfg, dynamics_pitch_deg=1.5)
    speed = np.random.default_rng(seed_for("scene", 0, "train", 3)).uniform(*cfg.speed_mps)  # the scene's first draw
    dyn = Dynamics.draw(np.random.default_rng(seed_for("dynamics", 0, "train", 3)), speed, 1.5)
    nose = np.array([p[2, 0] for p in scene.poses])  # z of the forward axis: < 0 nose down
    accel = np.array([dyn.accel(t) for t in scene.times])
    assert (accel < -0.5).sum() > 3 and (accel > 0.5).sum() > 3
    assert (nose[accel < -0.5] < 0).all() and (nose[accel > 0.5] > 0).all()  # braking: nose down
    assert np.abs(np.degrees(np.arcsin(nose))).max() <= 1.5 + 1e-6
    step = np.linalg.norm(np.diff(scene.poses[:, :2, 3], axis=0), axis=1) / 0.5
    assert step.max() - step.min() > 1.0  # the speed varies


def test_weather_night_is_darker_lamps_light_the_road_and_rain_darkens_the_asphalt():
    rig = load_rig("nuscenes-n015").resized((64, 176))
    road = flat_town("w")
    world = World(road, lamps=np.array([[8.0, 4.0, 6.0]]))
    cfg = RenderConfig(noise_std=0.0)
    rng = np.random.default_rng(3)
    images = {}
    for condition in ("clear", "overcast", "rain", "dusk", "night"):
        light = Lighting.weathered(np.random.default_rng(3), condition)
        assert light.condition == condition
        images[condition] = Renderer(road, cfg, world).render(np.eye(4), rig, lighting=light)["images"].astype(float)
    assert images["night"].mean() < 0.35 * images["clear"].mean()
    assert images["dusk"].mean() < images["clear"].mean()
    front = images["night"][1]  # CAM_FRONT: the lamp at (8, 4, 6) lights the road under it
    cam = rig.cameras[1]
    pix, _ = project(
        apply_transform(
            invert_transform(torch.from_numpy(cam.ego_T_cam)),
            torch.tensor([[8.0, 4.0, 0.0], [14.0, -6.0, 0.0]], dtype=torch.float64),
        ),
        torch.from_numpy(cam.intrinsics),
    )
    (u0, v0), (u1, v1) = (tuple(int(round(c)) for c in p) for p in pix.tolist())
    assert front[v0, u0].mean() > 2 * front[v1, u1].mean()
    wet, dry = Lighting.weathered(rng, "rain"), Lighting.weathered(rng, "overcast")
    assert wet.wet > 0.5 and dry.wet == 0 and wet.fog_m > 0
    with pytest.raises(ValueError, match="lighting condition 'fog'"):
        Lighting.weathered(rng, "fog")


@pytest.fixture(scope="module")
def real_cfg():
    return load_config(
        "synthetic-real",
        [
            "data.synthetic.scenes={train: 2, val: 1, test: 1}",
            "data.synthetic.towns={train: 1, val: 1, test: 1}",
            "data.synthetic.frames=3",
        ],
    )


def test_traffic_adds_vehicles_and_pedestrians_walking_over_the_crossings(real_cfg):
    world = cached_world(0, "train", 0, _realism(real_cfg))
    town = world.town
    base = [b for b in town.boxes_at(0.0) if b.kind in ("vehicle", "truck")]
    now = world.boxes_at(0.0)
    cars = [b for b in now if b.kind in ("vehicle", "truck")]
    people = [b for b in now if b.kind == "pedestrian"]
    assert len(cars) >= 1.8 * len(base) and len(people) > 5
    crossings = shapely.unary_union(town.map.geometries("ped_crossing")).buffer(3.0)
    walkers = [m for m in world.extra_moving if m.box.kind == "pedestrian"]
    assert walkers and all(crossings.contains(shapely.Point(m.at(t).x, m.at(t).y)) for m in walkers for t in (0, 3, 7))
    assert all(w.speed <= 1.6 for w in walkers)
    # standing on the terrain: every box's base is at the ground under it
    for b in now[:50]:
        if b.kind not in ("building", "tree_crown"):
            assert b.z0 == pytest.approx(float(world.terrain.height(b.x, b.y)[0]), abs=1e-6)


def test_worn_paint_is_faded_partly_missing_and_the_same_every_time(real_cfg):
    world = cached_world(0, "train", 0, _realism(real_cfg))
    paint = [(rgb, polys) for rgb, polys in world.wear.layers if rgb[2] > rgb[0] - 30 and rgb[0] > 90]  # whites
    shades = {rgb for rgb, _ in paint}
    assert len(shades) >= 3  # several fade levels
    drawn = sum(shapely.area(np.array(list(p), dtype=object)).sum() for _, p in paint)
    full = sum(p.area for p in world.town.paint.white)
    assert 0.55 * full < drawn < 0.95 * full  # some pieces gone
    again = cached_world.__wrapped__(0, "train", 0, _realism(real_cfg))
    assert [rgb for rgb, _ in again.wear.layers] == [rgb for rgb, _ in world.wear.layers]


def test_the_switches_are_in_the_cache_settings_and_off_is_the_flat_world(real_cfg, tmp_path):
    flat = load_config("synthetic-demo")
    assert "realism" not in render_settings(flat, "train")  # the flat world's caches stay valid
    assert cached_world(0, "train", 0, _realism(flat)) is None
    settings = render_settings(real_cfg, "train")["realism"]
    assert all(settings[k] for k in ("terrain", "shadows", "surface", "weather", "traffic", "dynamics"))
    from bimapper.synthetic.cache import write_dataset_info

    write_dataset_info(flat, tmp_path, "train")
    (tmp_path / "train").mkdir()
    (tmp_path / "train" / "0000").mkdir()
    with pytest.raises(ConfigError, match="realism: cache null"):
        check_cache(load_config("synthetic-real"), "train", tmp_path)
    with pytest.raises(ConfigError, match="max_grade within"):
        load_config("synthetic-real", ["data.synthetic.realism.max_grade=0.5"])


def test_a_realistic_sample_renders_with_the_ego_off_the_plane(real_cfg):
    sample = render_sample(real_cfg, "train", 1, 2)
    assert sample["images"].shape == (6, 3, 64, 192) and sample["images"].dtype == np.uint8
    pose = sample["ego_pose"]
    assert abs(pose[2, 3]) > 1e-3  # resting on the terrain
    assert pose == pytest.approx(scene_of(real_cfg, "train", 1).poses[2])
    again = render_sample(real_cfg, "train", 1, 2)
    assert np.array_equal(again["images"], sample["images"])


def test_viz_realism_writes_the_switch_picture(real_cfg, tmp_path):
    from bimapper.cli import main

    out = tmp_path / "realism.png"
    sets = [
        "--set",
        "data.synthetic.scenes={train: 2, val: 1, test: 1}",
        "--set",
        "data.synthetic.towns={train: 1, val: 1, test: 1}",
        "--set",
        "data.synthetic.frames=3",
    ]
    assert main(["viz", "realism", "--config", "synthetic-real", *sets, "--index", "4", "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG" and out.stat().st_size > 50_000

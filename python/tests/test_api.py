"""The Python API against ground truth and closed forms written here, and
its errors: bad arrays raise ValueError or TypeError, never crash."""

import numpy as np
import pytest

import vsphere
from vsphere import _vsphere
from conftest import BOARD, CALIB, SCENARIOS

CALIBRATIONS = sorted(CALIB.glob("*.toml"))


def test_every_model_has_a_calibration_here():
    models = {vsphere.load_camera(p).model for p in CALIBRATIONS}
    assert models == set(vsphere.MODELS)


def pixel_grid(camera, step=37):
    u, v = np.meshgrid(np.arange(0, camera.width, step), np.arange(0, camera.height, step))
    return np.column_stack([u.ravel(), v.ravel()]).astype(float)


@pytest.mark.parametrize("path", CALIBRATIONS, ids=lambda p: p.stem)
def test_lift_then_project_gives_the_pixel_back(path):
    camera = vsphere.load_camera(path)
    pixels = pixel_grid(camera)
    valid = camera.valid(pixels)
    assert valid.dtype == bool and valid.shape == (len(pixels),)
    assert valid.sum() > 0.3 * len(pixels)
    rays = camera.lift(pixels)
    # NaN exactly where the mask says, unit rays elsewhere.
    assert np.array_equal(np.isnan(rays).any(axis=1), ~valid)
    np.testing.assert_allclose(np.linalg.norm(rays[valid], axis=1), 1.0, atol=1e-12)
    back = camera.project(rays[valid] * 3.7)
    assert np.isfinite(back).all()
    np.testing.assert_allclose(back, pixels[valid], atol=1e-6)


@pytest.mark.parametrize("path", CALIBRATIONS, ids=lambda p: p.stem)
def test_project_then_lift_gives_the_ray_back(path):
    camera = vsphere.load_camera(path)
    rng = np.random.default_rng(7)
    directions = rng.normal(size=(400, 3))
    directions[:, 2] = np.abs(directions[:, 2]) + 0.3
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    pixels = camera.project(directions * 2.0)
    seen = np.isfinite(pixels).all(axis=1)
    assert seen.sum() > 50
    np.testing.assert_allclose(camera.lift(pixels[seen]), directions[seen], atol=1e-9)


def test_unified_projection_is_the_papers_formula():
    # Eq. (1)-(2): m = (x, y) / (z + ξ‖X‖), p = K m; here ξ = 1, fu = fv = 303.
    camera = vsphere.load_camera(CALIB / "paper-catadioptric.toml")
    p = camera.parameters
    assert (p["fu"], p["u0"], p["v0"], p["xi"]) == (303.0, 652.0, 511.0, 1.0)
    points = np.array([[0.3, -0.2, 1.0], [1.0, 0.5, -0.2], [-0.4, 0.1, 0.05]])
    rho = np.linalg.norm(points, axis=1)
    denominator = points[:, 2] + p["xi"] * rho
    expected = np.column_stack([
        p["fu"] * points[:, 0] / denominator + p["u0"],
        p["fv"] * points[:, 1] / denominator + p["v0"],
    ])
    np.testing.assert_allclose(camera.project(points), expected, rtol=0, atol=1e-9)


def test_double_sphere_projection_is_usenkos_formula():
    camera = vsphere.load_camera(CALIB / "fisheye-ds.toml")
    p = camera.parameters
    x, y, z = np.array([[0.5, -0.3, 0.4], [0.1, 0.2, 1.0]]).T
    d1 = np.sqrt(x * x + y * y + z * z)
    d2 = np.sqrt(x * x + y * y + (p["xi"] * d1 + z) ** 2)
    denominator = p["alpha"] * d2 + (1 - p["alpha"]) * (p["xi"] * d1 + z)
    expected = np.column_stack([p["fu"] * x / denominator + p["u0"], p["fv"] * y / denominator + p["v0"]])
    np.testing.assert_allclose(camera.project(np.column_stack([x, y, z])), expected, atol=1e-9)


def test_rows_without_a_pixel_or_a_ray_are_nan():
    camera = vsphere.load_camera(CALIB / "paper-perspective.toml")
    pixels = camera.project([[0.0, 0.0, -1.0], [0.1, 0.0, 1.0]])
    assert np.isnan(pixels[0]).all() and np.isfinite(pixels[1]).all()
    single = camera.project([0.1, 0.0, 1.0])
    assert single.shape == (2,)
    np.testing.assert_array_equal(single, pixels[1])
    assert camera.project(np.zeros((0, 3))).shape == (0, 2)


@pytest.mark.parametrize(
    "call",
    [
        lambda c: c.project(np.zeros((4, 2))),
        lambda c: c.project(np.zeros((2, 3, 1))),
        lambda c: c.lift(np.zeros((4, 3))),
        lambda c: c.valid(np.zeros(5)),
        lambda c: vsphere.homography_on_sphere(np.ones((5, 3)), np.ones((4, 3))),
        lambda c: vsphere.decompose(np.eye(4), np.ones((4, 3)), np.ones((4, 3))),
        lambda c: vsphere.render(SCENARIOS / "exp1-ideal.toml", np.eye(3)),
        lambda c: vsphere.render(SCENARIOS / "exp1-ideal.toml", np.diag([1.0, 2.0, 1.0, 1.0])),
        lambda c: vsphere.render(SCENARIOS / "exp1-ideal.toml", "sideways"),
        lambda c: vsphere.detect(np.zeros((4, 4, 2), np.uint8)),
        lambda c: vsphere.homography_on_sphere(np.zeros((4, 3)), np.ones((4, 3))),
        lambda c: vsphere.simulate(SCENARIOS / "exp1-ideal.toml", sim__tol=float("nan")),
    ],
)
def test_wrong_shapes_and_values_raise_value_error(call):
    camera = vsphere.load_camera(CALIB / "paper-perspective.toml")
    with pytest.raises(ValueError):
        call(camera)


@pytest.mark.parametrize(
    "call",
    [
        lambda c: c.project(np.array([["a", "b", "c"]])),
        lambda c: c.lift(np.zeros((3, 2), dtype=complex)),
        lambda c: vsphere.detect(np.zeros((8, 8))),
        lambda c: vsphere.load_camera(42),
        lambda c: vsphere.simulate(SCENARIOS / "exp1-ideal.toml", sim__tol=object()),
    ],
)
def test_wrong_dtypes_raise_type_error(call):
    camera = vsphere.load_camera(CALIB / "paper-perspective.toml")
    with pytest.raises(TypeError):
        call(camera)


def test_the_native_module_checks_too():
    # Called without the wrappers, wrong arrays still raise.
    camera = vsphere.load_camera(CALIB / "paper-perspective.toml")._native
    with pytest.raises(ValueError, match=r"expected an \(N, 3\) array, got shape \(2, 2\)"):
        camera.project(np.zeros((2, 2)))
    with pytest.raises(TypeError):
        camera.project(np.zeros((2, 3), dtype=np.float32))
    with pytest.raises(TypeError):
        camera.lift([[1.0, 2.0]])
    with pytest.raises(ValueError):
        _vsphere.detect(np.zeros((0, 5), np.uint8))


def test_file_errors_carry_the_command_lines_message(tmp_path):
    with pytest.raises(vsphere.ConfigError, match="cannot read"):
        vsphere.load_camera(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text('model = "unified"\nfu = -3.0\nfv = 1.0\nu0 = 1.0\nv0 = 1.0\nxi = 0.0\nwidth = 10\nheight = 10\n')
    with pytest.raises(vsphere.ConfigError, match=r"bad\.toml.*fu"):
        vsphere.load_camera(bad)
    with pytest.raises(vsphere.ConfigError, match="lambda"):
        vsphere.simulate(SCENARIOS / "exp1-ideal.toml", stages__control__lambda=-1.0)


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def plane_views(noise=0.0, seed=3):
    """Bearings of 12 points of the plane n*ᵀX = d* in the desired frame and
    in the current one, with cRc*, ctc* known."""
    rng = np.random.default_rng(seed)
    normal, depth = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0]), 2.0
    xy = rng.uniform(-0.8, 0.8, size=(12, 2))
    z = (depth - normal[0] * xy[:, 0] - normal[1] * xy[:, 1]) / normal[2]
    desired_points = np.column_stack([xy, z])
    current_from_desired_r = rotation([0.3, 1.0, -0.2], 0.6)
    current_from_desired_t = np.array([0.2, -0.1, 0.3])
    current_points = desired_points @ current_from_desired_r.T + current_from_desired_t
    bearing = lambda p: p / np.linalg.norm(p, axis=1)[:, None]
    current = bearing(current_points + rng.normal(scale=noise, size=current_points.shape))
    return bearing(desired_points), current, current_from_desired_r, current_from_desired_t / depth, normal


@pytest.mark.parametrize("noise", [0.0, 1e-3])
def test_homography_and_decomposition_recover_the_true_motion(noise):
    desired, current, r_true, t_true, n_true = plane_views(noise)
    h = vsphere.homography_on_sphere(current, desired)
    h_true = r_true + np.outer(t_true, n_true)
    h_true /= np.linalg.svd(h_true, compute_uv=False)[1]
    tolerance = 1e-9 if noise == 0 else 2e-2
    np.testing.assert_allclose(h, h_true, atol=tolerance)
    # Two motions keep the points in front; the prior normal picks one.
    # With the default prior (0, 0, 1) it is the other one here, whose n*
    # is nearer z: the plane's two readings are the paper's ambiguity.
    other = vsphere.decompose(h, desired, current)
    assert other["normal_desired"][2] > n_true[2]
    d = vsphere.decompose(h, desired, current, prior_normal=n_true)
    assert d["cheiral"] and len(d["candidates"]) == 4
    chosen = d["candidates"][d["chosen"]]
    np.testing.assert_array_equal(chosen["rotation_current_from_desired"], d["rotation_current_from_desired"])
    angle = np.arccos(np.clip((np.trace(d["rotation_current_from_desired"].T @ r_true) - 1) / 2, -1, 1))
    assert angle <= (1e-8 if noise == 0 else 1e-2)
    np.testing.assert_allclose(d["translation_over_depth"], t_true, atol=10 * tolerance)
    np.testing.assert_allclose(d["normal_desired"], n_true, atol=10 * tolerance)
    # θu is the rotation's axis times its angle (the θu sign convention).
    theta_u = d["theta_u_current_from_desired"]
    np.testing.assert_allclose(rotation(theta_u, np.linalg.norm(theta_u)), d["rotation_current_from_desired"], atol=1e-12)
    if noise:
        refined = vsphere.homography_on_sphere(current, desired, refine_steps=3)
        assert np.isfinite(refined).all() and not np.array_equal(refined, h)


def test_a_pipeline_from_a_dict_steps_on_pixels_and_on_images():
    info = vsphere.load_scenario(SCENARIOS / "exp1-images-ideal.toml")
    camera = info["true_camera"]
    desired_image = vsphere.render(SCENARIOS / "exp1-images-ideal.toml", "desired")
    start_image = vsphere.render(SCENARIOS / "exp1-images-ideal.toml", "start")
    assert desired_image.shape == (camera.height, camera.width) and desired_image.dtype == np.uint8
    stages = {"detector": {"kind": "apriltag", "decimate": 2.0, "refine": "great-circle"},
              "control": {"kind": "virtual-sphere", "lambda": 0.1, "r_hat": 0.2, "pair": {"p1": "c4", "p2": "c5"}}}
    pipeline = vsphere.Pipeline({"camera": camera, "board": BOARD, "desired": desired_image, "stages": stages})
    assert pipeline.pair == ("c4", "c5") and len(pipeline.desired) == 45
    step = pipeline.step(start_image)
    # The first iteration of the command line's run of the same scenario.
    first = vsphere.simulate(SCENARIOS / "exp1-images-ideal.toml", sim__max_iterations=1).log
    screw = [first[k][0] for k in ("vx", "vy", "vz", "wx", "wy", "wz")]
    np.testing.assert_allclose(step["velocity"], screw, atol=1e-12)
    assert set(step["timings"]) == {"detect", "lift", "homography", "decompose", "control"}
    assert step["e"].shape == (6,) and step["interaction"].shape == (6, 6)
    # The same observation as pixels gives the same screw.
    again = pipeline.step(step["points"])
    np.testing.assert_array_equal(again["velocity"], step["velocity"])
    assert "detect" not in again["timings"]


def test_pipeline_errors_name_the_field():
    info = vsphere.load_scenario(SCENARIOS / "exp1-ideal.toml")
    desired = {"c0": (1.0, 2.0)}
    with pytest.raises(vsphere.ConfigError, match="lambda"):
        vsphere.Pipeline({"camera": info["true_camera"], "board": BOARD, "desired": desired,
                          "stages": {"control": {"kind": "virtual-sphere", "lambda": -2.0}}})
    with pytest.raises(ValueError, match="unknown"):
        vsphere.Pipeline({"camera": info["true_camera"], "board": BOARD, "desired": desired, "extra": 1})
    with pytest.raises(ValueError, match="not a point of the board"):
        vsphere.Pipeline({"camera": info["true_camera"], "board": BOARD, "desired": {"c99": (1.0, 2.0)}})
    with pytest.raises(vsphere.VsphereError, match="target lost"):
        vsphere.Pipeline({"camera": info["true_camera"], "board": BOARD, "desired": desired})
    pipeline = vsphere.Pipeline.from_scenario(SCENARIOS / "exp1-ideal.toml")
    with pytest.raises(vsphere.VsphereError, match="target lost"):
        pipeline.step({"c0": (652.0, 511.0)})
    with pytest.raises(ValueError, match="must be finite"):
        pipeline.step({"c0": (float("nan"), 511.0)})
    with pytest.raises(ValueError, match="the image is 8×8 px"):
        pipeline.step(np.zeros((8, 8), np.uint8))


def test_detect_finds_the_rendered_tags_at_their_true_corners():
    scenario = SCENARIOS / "exp1-images-ideal.toml"
    info = vsphere.load_scenario(scenario)
    image = vsphere.render(scenario, "desired")
    tags = vsphere.detect(image, {"decimate": 1.0})
    assert sorted(t["id"] for t in tags) == list(range(9))
    # The truth, projected here: corner k of tag id is board point t{id}k{k}.
    pose = info["desired_from_board"]
    camera = info["true_camera"]
    for tag in tags:
        names = [f"t{tag['id']}k{k}" for k in range(4)]
        board = np.array([info["board_points"][n] for n in names])
        truth = camera.project(board @ pose[:3, :3].T + pose[:3, 3])
        assert tag["corners"].shape == (4, 2) and tag["family"] == "tag36h11"
        assert np.abs(tag["corners"] - truth).max() < 0.5
        assert tag["hamming"] == 0 and tag["decision_margin"] > 50
    # Colour images are read as their luma.
    rgb = np.repeat(image[:, :, None], 3, axis=2)
    assert [t["id"] for t in vsphere.detect(rgb, {"decimate": 1.0})] == [t["id"] for t in tags]


def test_render_of_a_matrix_pose_equals_the_named_one():
    scenario = SCENARIOS / "exp1-images-ideal.toml"
    info = vsphere.load_scenario(scenario)
    by_name = vsphere.render(scenario, "start")
    by_matrix = vsphere.render(scenario, info["desired_from_start"])
    np.testing.assert_array_equal(by_name, by_matrix)
    assert not np.array_equal(by_name, vsphere.render(scenario))

"""Heightmaps and back-projection against exact ray-cast frames of boxes (geometry: the oracle)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pushgrasp.hal.interfaces import CameraIntrinsics, RGBDFrame
from pushgrasp.perception.heightmap import FILL_MODES, Heightmaps, heightmaps
from pushgrasp.perception.pointcloud import backproject, project
from pushgrasp.perception.synthetic import Box, look_at, render_boxes, true_heightmap
from pushgrasp.workspace import Workspace

WS = Workspace()
K = CameraIntrinsics(640, 480, 615.0, 615.0, 319.5, 239.5)
# Oblique view from the far side of the table (like the sim camera but tilted), and a second
# camera somewhere else entirely, rolled about its optical axis.
T_A = look_at((-0.50, 0.45, 0.70), (-0.50, 0.0, 0.0))
T_B = look_at((-0.80, -0.30, 0.90), (-0.50, 0.0, 0.0), up=(0.0, 1.0, 0.0))
BOX = Box(center=(-0.53, 0.041, 0.0325), size=(0.101, 0.052, 0.065), yaw=0.47, color=(210, 30, 40))
CUBE = Box(center=(-0.38, -0.09, 0.025), size=(0.05, 0.05, 0.05), yaw=-0.2, color=(20, 180, 40))


def _within_one_pixel(mask: np.ndarray, truth: np.ndarray) -> None:
    """Every cell where ``mask`` and ``truth`` disagree lies within one pixel of truth's edge."""
    k = np.ones((3, 3), np.uint8)
    grown = cv2.dilate(truth.astype(np.uint8), k).astype(bool)
    shrunk = cv2.erode(truth.astype(np.uint8), k).astype(bool)
    assert not (mask & ~grown).any(), f"{int((mask & ~grown).sum())} cells beyond 1 px outside"
    assert not (shrunk & ~mask).any(), f"{int((shrunk & ~mask).sum())} cells missing inside"


@pytest.fixture(scope="module")
def frames():
    boxes = [BOX, CUBE]
    return boxes, render_boxes(K, T_A, boxes), render_boxes(K, T_B, boxes)


def test_backproject_matches_hand_computed_pixel_and_inverts_project():
    T = look_at((0.1, 0.2, 1.0), (0.0, 0.0, 0.0))
    depth = np.zeros((480, 640), np.float32)
    depth[100, 400] = 0.8  # row v = 100, column u = 400
    pts = backproject(depth, K, T)
    assert pts.shape == (1, 3)
    p_cam = np.array([(400 - 319.5) / 615.0 * 0.8, (100 - 239.5) / 615.0 * 0.8, 0.8])
    np.testing.assert_allclose(pts[0], T[:3, :3] @ p_cam + T[:3, 3], atol=1e-12)
    uv, z = project(pts, K, T)
    np.testing.assert_allclose(uv[0], [400.0, 100.0], atol=1e-9)
    np.testing.assert_allclose(z, [0.8], atol=1e-12)


def test_backproject_skips_unknown_depth_and_names_bad_input():
    depth = np.full((480, 640), 0.5, np.float32)
    depth[0, :10] = np.nan
    depth[1, :5] = 0.0
    pts, index = backproject(depth, K, np.eye(4), return_index=True)
    assert pts.shape == (480 * 640 - 15, 3) and index[0] == 10
    with pytest.raises(ValueError, match="intrinsics"):
        backproject(np.zeros((10, 10), np.float32), K, np.eye(4))
    with pytest.raises(ValueError, match="rotation"):
        backproject(depth, K, np.diag([1.0, 1.0, -1.0, 1.0]))


def test_box_footprint_within_one_pixel_and_height_within_2mm(frames):
    boxes, frame_a, _ = frames
    hm = heightmaps(frame_a, WS, fill="zero")
    assert hm.height.shape == (224, 224) and hm.height.dtype == np.float32
    assert hm.color.shape == (224, 224, 3) and hm.color.dtype == np.uint8
    for box in boxes:
        truth = true_heightmap(WS, [box]) > 0
        seen = hm.height > 0.5 * box.size[2]
        near = cv2.dilate(truth.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
        _within_one_pixel(seen & near, truth)
        inner = cv2.erode(truth.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        assert np.abs(hm.height[inner] - box.size[2]).max() <= 0.002
        assert (hm.color[inner] == box.color).all()  # colour of the box top


def test_row_follows_y_and_col_follows_x(frames):
    _, frame_a, _ = frames
    hm = heightmaps(frame_a, WS)
    r, c = WS.xy_to_pixel(CUBE.center[0], CUBE.center[1])
    assert abs(hm.height[r, c] - 0.05) < 0.002
    # The cube is at larger x (col) and smaller y (row) than the box.
    rb, cb = WS.xy_to_pixel(BOX.center[0], BOX.center[1])
    assert c > cb and r < rb and abs(hm.height[rb, cb] - BOX.size[2]) < 0.002


def test_other_camera_pose_gives_the_same_heightmap(frames):
    boxes, frame_a, frame_b = frames
    ha = heightmaps(frame_a, WS, fill="border_min").height
    hb = heightmaps(frame_b, WS, fill="border_min").height
    truth = true_heightmap(WS, boxes)
    # Away from the 1-pixel band around each footprint edge, both views agree with truth (and
    # hence with each other) to 2 mm, shadows included.
    edges = np.zeros(truth.shape, bool)
    for box in boxes:
        m = (true_heightmap(WS, [box]) > 0).astype(np.uint8)
        k = np.ones((3, 3), np.uint8)
        edges |= cv2.dilate(m, k).astype(bool) & ~cv2.erode(m, k).astype(bool)
    assert np.abs(ha - truth)[~edges].max() <= 0.002
    assert np.abs(hb - truth)[~edges].max() <= 0.002
    assert np.abs(ha - hb)[~edges].max() <= 0.002


def test_points_above_ceiling_and_outside_workspace_are_dropped():
    tall = Box(center=(-0.5, 0.0, 0.10), size=(0.06, 0.06, 0.20))
    outside = Box(center=(-0.20, 0.0, 0.05), size=(0.05, 0.05, 0.10))  # x > x_max
    T = look_at((-0.45, 0.0, 0.9), (-0.45, 0.0, 0.0), up=(1.0, 0.0, 0.0))
    frame = render_boxes(K, T, [tall, outside])
    low_ceiling = Workspace(z_max=0.12)
    hm = heightmaps(frame, low_ceiling, fill="zero")
    assert hm.height.max() <= 0.12
    r, c = low_ceiling.xy_to_pixel(-0.5, 0.0)
    assert not hm.valid[r, c]  # the 0.20 m top was dropped and the camera sees nothing below it
    hm_full = heightmaps(frame, WS, fill="zero")
    assert abs(hm_full.height[r, c] - 0.20) < 0.002
    # Nothing of the outside box lands on the grid: the right-most columns are table.
    assert hm_full.height[:, -3:].max() < 0.002


def test_fill_modes_on_missing_depth_and_on_shadows(frames):
    boxes, frame_a, _ = frames
    truth = true_heightmap(WS, boxes)
    depth = frame_a.depth.copy()
    # Knock out depth over the middle of the box top (a specular patch on a real sensor).
    uv, _ = project(np.array([BOX.center[0], BOX.center[1], BOX.size[2]]), K, T_A)
    u, v = np.round(uv[0]).astype(int)
    depth[v - 6 : v + 7, u - 6 : u + 7] = np.nan
    frame = RGBDFrame(frame_a.color, depth, K, T_A)
    r, c = WS.xy_to_pixel(BOX.center[0], BOX.center[1])
    results = {mode: heightmaps(frame, WS, fill=mode) for mode in FILL_MODES}
    for mode, hm in results.items():
        assert isinstance(hm, Heightmaps) and hm.fill == mode
        assert not hm.valid[r, c], "the knocked-out patch must leave a hole"
        assert (hm.height >= 0).all()
    assert results["zero"].height[r, c] == 0.0
    assert abs(results["border_min"].height[r, c] - BOX.size[2]) < 0.002
    assert abs(results["nearest"].height[r, c] - BOX.size[2]) < 0.002
    assert (results["border_min"].color[r, c] == BOX.color).all()
    # Shadows (cells behind the boxes that no ray reaches, more than one pixel off a footprint)
    # are table: zero and border_min get them right, nearest copies box tops into them.
    near_box = cv2.dilate((truth > 0).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    shadow = ~results["zero"].valid & ~near_box
    assert shadow.sum() > 50
    assert np.abs(results["border_min"].height[shadow]).max() < 0.002
    assert np.abs(results["nearest"].height[shadow]).max() > 0.02


def test_empty_frame_and_bad_fill():
    frame = RGBDFrame(
        np.zeros((480, 640, 3), np.uint8), np.zeros((480, 640), np.float32), K, T_A
    )
    for mode in FILL_MODES:
        hm = heightmaps(frame, WS, fill=mode)
        assert not hm.valid.any() and (hm.height == 0).all()
    with pytest.raises(ValueError, match="fill"):
        heightmaps(frame, WS, fill="bilinear")


def test_noise_and_below_table_points_are_clipped_at_zero():
    overhead = look_at((-0.5, 0.0, 0.75), (-0.5, 0.0, 0.0), up=(1.0, 0.0, 0.0))
    frame = render_boxes(K, overhead, [], depth_noise=0.002, rng=np.random.default_rng(3))
    hm = heightmaps(frame, WS, fill="zero")
    assert hm.valid.mean() > 0.99
    assert hm.height.min() >= 0.0 and 0.002 < hm.height.max() < 0.012
    assert (hm.height == 0).mean() > 0.1  # below-table points clipped to exactly 0


def test_border_fill_closes_sampling_gaps_of_a_far_oblique_view():
    far = look_at((-1.0, -0.30, 1.0), (-0.5, 0.0, 0.0), up=(1.0, 1.0, 0.3))
    frame = render_boxes(K, far, [BOX])
    raw = heightmaps(frame, WS, fill="zero")
    filled = heightmaps(frame, WS, fill="border_min")
    assert 0.05 < (~raw.valid).mean() < 0.4  # about 1 camera pixel per cell: gaps everywhere
    truth = true_heightmap(WS, [BOX])
    inner = cv2.erode((truth > 0).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    gaps_on_top = inner & ~raw.valid
    assert gaps_on_top.sum() > 10
    assert np.abs(filled.height[gaps_on_top] - BOX.size[2]).max() <= 0.002
    k = np.ones((3, 3), np.uint8)
    m = (truth > 0).astype(np.uint8)
    edge = cv2.dilate(m, k).astype(bool) & ~cv2.erode(m, k).astype(bool)
    assert np.abs(filled.height - truth)[~edge].max() <= 0.002  # table gaps and shadow too
    assert np.abs(raw.height - truth)[~edge].max() > 0.05  # while "zero" leaves holes in the top


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_random_boxes_and_cameras_agree_with_geometry(seed):
    rng = np.random.default_rng(seed)
    eye = (-0.5 + rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.75, 0.95))
    T = look_at(eye, (-0.5, 0.0, 0.0), up=tuple(rng.normal(size=3)))
    boxes = []
    for _ in range(3):
        size = tuple(rng.uniform([0.03, 0.03, 0.02], [0.10, 0.06, 0.10]))
        center = (rng.uniform(-0.66, -0.34), rng.uniform(-0.16, 0.16), size[2] / 2)
        boxes.append(Box(center, size, float(rng.uniform(0, np.pi))))
    frame = render_boxes(K, T, boxes)
    hm = heightmaps(frame, WS, fill="border_min")
    truth = true_heightmap(WS, boxes)
    k = np.ones((3, 3), np.uint8)
    fp = (truth > 0).astype(np.uint8)
    edge = cv2.dilate(fp, k).astype(bool) & ~cv2.erode(fp, k).astype(bool)
    err = np.abs(hm.height - truth)[~edge]
    # Away from footprint edges every cell is right to 2 mm, except where a taller box hides a
    # lower one from this camera (its shadow is filled with the table): allow 0.1 % of cells
    # ("nearest" fails this with 0.8-0.9 %: it smears box tops into their shadows).
    assert np.mean(err > 0.002) < 0.001
    assert np.median(err) < 1e-4

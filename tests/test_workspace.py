"""The workspace grid (docs/ARCHITECTURE.md): 224 x 224 at 2 mm, row follows y, col follows x."""

import numpy as np
import pytest

from pushgrasp.workspace import Workspace


def test_default_grid_is_paper_size():
    ws = Workspace()
    assert ws.shape == (224, 224)
    assert ws.x_max - ws.x_min == pytest.approx(0.448)


def test_pixel_centres_and_inverse():
    ws = Workspace()
    x, y = ws.pixel_to_xy(0, 0)
    assert (x, y) == pytest.approx((ws.x_min + 0.001, ws.y_min + 0.001))
    x, y = ws.pixel_to_xy(10, 200)  # row 10 follows y, col 200 follows x
    assert x == pytest.approx(ws.x_min + 200.5 * 0.002)
    assert y == pytest.approx(ws.y_min + 10.5 * 0.002)
    rng = np.random.default_rng(0)
    for row, col in rng.integers(0, 224, size=(100, 2)):
        assert ws.xy_to_pixel(*ws.pixel_to_xy(row, col)) == (row, col)


def test_contains_with_margin():
    ws = Workspace()
    cx, cy = ws.center
    assert ws.contains(cx, cy)
    assert ws.contains(ws.x_min, cy)
    assert not ws.contains(ws.x_min, cy, margin=0.01)
    assert not ws.contains(ws.x_max + 1e-6, cy)


@pytest.mark.parametrize(
    "kwargs, word",
    [({"x_min": 0.1, "x_max": 0.0}, "empty"), ({"resolution": 0.0}, "resolution"),
     ({"z_max": -1.0}, "z_max")],
)
def test_bad_workspace_names_the_field(kwargs, word):
    with pytest.raises(ValueError, match=word):
        Workspace(**kwargs)


def test_grown_adds_whole_pixels_on_every_side_on_the_same_grid():
    """Workspace.grown (a heightmap's view margin): pixel (r + m, c + m) of the grown box is
    pixel (r, c) of the workspace, and the box keeps its table, ceiling and resolution."""
    ws = Workspace()
    big = ws.grown(12)
    assert big.shape == (248, 248) and ws.grown(0) == ws
    assert (big.z_table, big.z_max, big.resolution) == (ws.z_table, ws.z_max, ws.resolution)
    for r, c in ((0, 0), (100, 7), (223, 223)):
        assert big.pixel_to_xy(r + 12, c + 12) == pytest.approx(ws.pixel_to_xy(r, c))
    assert big.contains(ws.x_min - 0.02, ws.y_max + 0.02)
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="whole number of pixels"):
            ws.grown(bad)

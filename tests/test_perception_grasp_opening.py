"""The fitted grasp opening against hand-computed geometry on synthetic heightmaps."""

import math

import numpy as np
import pytest

from pushgrasp.perception.grasp_opening import (
    FINGER_LENGTH,
    along_thin_wall,
    clear_opening,
    encloses_something,
    fit_grasp_opening,
    surrounded,
    walls_reach,
)
from pushgrasp.workspace import Workspace

WS = Workspace()  # 224 x 224 pixels of 2 mm
ROW, COL = 112, 112  # the grasp pixel; its centre is the workspace centre
MAX = 0.110
CLEAR = 0.010
PAD_T, PAD_W = 0.010, 0.020


def box(h: np.ndarray, x0: float, x1: float, y0: float, y1: float, height: float) -> None:
    """Raise a box whose x and y spans (m) are relative to the grasp pixel's centre."""
    cx, cy = WS.pixel_to_xy(ROW, COL)
    xs = WS.x_min + (np.arange(h.shape[1]) + 0.5) * WS.resolution - cx
    ys = WS.y_min + (np.arange(h.shape[0]) + 0.5) * WS.resolution - cy
    mask = ((ys[:, None] > y0) & (ys[:, None] < y1) & (xs[None, :] > x0) & (xs[None, :] < x1))
    h[mask] = np.maximum(h[mask], height)


def fit(h: np.ndarray, theta: float = 0.0, tip: float = 0.014, clearance: float = CLEAR) -> float:
    return fit_grasp_opening(h, ROW, COL, theta, tip, WS, MAX, clearance, PAD_T, PAD_W)


def cube_map() -> np.ndarray:
    h = np.zeros(WS.shape)
    box(h, -0.025, 0.025, -0.025, 0.025, 0.05)  # a 5 cm cube centred on the grasp point
    return h


def test_isolated_cube_opens_to_its_width_plus_the_clearance_each_side():
    w = fit(cube_map())
    assert w == pytest.approx(0.05 + 2 * CLEAR, abs=0.0045)  # 2 mm pixels on each side


def test_cube_turned_45_degrees_opens_to_its_diagonal():
    w = fit(cube_map(), theta=math.pi / 4)  # the jaw now runs along the cube's diagonal
    assert w == pytest.approx(0.05 * math.sqrt(2) + 2 * CLEAR, abs=0.006)


def test_neighbour_leaves_only_the_gap_for_the_pad():
    h = cube_map()
    box(h, 0.041, 0.08, -0.03, 0.03, 0.05)  # a block 16 mm beyond the cube's +x face
    w = fit(h)
    d = w / 2
    assert 0.025 <= d <= 0.041 - PAD_T + 0.002  # the pad fits between cube and neighbour
    assert d < 0.025 + CLEAR  # the clearance gave way to the neighbour


def test_neighbour_across_the_jaw_does_not_change_the_opening():
    h = cube_map()
    box(h, -0.05, 0.05, 0.03, 0.06, 0.05)  # beside the cube, off the jaw axis and the pads
    assert fit(h) == pytest.approx(fit(cube_map()))


def test_no_clear_opening_falls_back_to_fully_open():
    h = cube_map()
    box(h, -0.2, 0.2, -0.2, 0.2, 0.03)  # a tray of 3 cm everywhere: every pad lands on it
    assert fit(h, tip=0.014) == MAX


def test_low_neighbour_below_the_fingertips_is_not_in_the_way():
    h = cube_map()
    box(h, 0.03, 0.09, -0.03, 0.03, 0.015)  # 1.5 cm high: under tip + 5 mm tolerance
    assert fit(h, tip=0.014) == pytest.approx(fit(cube_map()))


def test_bare_table_gives_the_clearance_only():
    assert fit(np.zeros(WS.shape), tip=0.002) == pytest.approx(2 * CLEAR, abs=0.0021)


def test_pads_beyond_the_heightmap_count_as_clear():
    h = np.zeros(WS.shape)
    h[0:15, 100:125] = 0.05  # a block over the map's first 15 rows (3 cm)
    # grasp at row 5 with the jaw along the rows: the -row pad leaves the map 1.1 cm out, the
    # +row pad clears the block's far face 1.9 cm out
    w = fit_grasp_opening(h, 5, 112, math.pi / 2, 0.014, WS, MAX, CLEAR, PAD_T, PAD_W)
    assert w == pytest.approx(2 * (0.019 + CLEAR), abs=0.0045)


@pytest.mark.parametrize("kw, name", [(dict(max_width=0.0), "max_width"),
                                      (dict(clearance=-0.01), "clearance"),
                                      (dict(finger_width=0.0), "finger_width")])
def test_bad_geometry_is_refused_by_name(kw, name):
    args = dict(max_width=MAX, clearance=CLEAR, finger_thickness=PAD_T, finger_width=PAD_W)
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        fit_grasp_opening(cube_map(), ROW, COL, 0.0, 0.014, WS, **args)


def encloses(h: np.ndarray, theta: float = 0.0, tip: float = 0.002, row: int = ROW,
             col: int = COL) -> bool:
    return encloses_something(h, row, col, theta, tip, WS, PAD_W)


def test_jaw_centred_on_bare_table_encloses_nothing_and_one_on_a_cube_does():
    h = cube_map()
    assert encloses(h, tip=0.014)  # centred on the cube's top
    assert encloses(h, theta=math.pi / 3, tip=0.014)
    assert not encloses(h, col=COL + 20)  # 4 cm beside the cube, along the jaw: bare table
    assert encloses(h, col=COL + 12)  # 2.4 cm along x: still on the cube (edge at 2.5 cm)
    # beside it across the jaw, the centre line is pad-wide (+-1 cm): at 3 cm it still
    # reaches the cube (edge at 2.5 cm), at 4 cm it does not
    assert encloses(h, row=ROW + 15) and not encloses(h, row=ROW + 20)


def test_centred_jaw_needs_the_object_on_both_sides_of_the_grasp_point_across_the_jaw():
    """both_sides (grasp_landing=centred): a grasp point 3 cm beside a 5 cm cube, across the
    jaw, reaches it with the pad's edge only (``enclosing`` takes it; the closing jaw would
    squeeze the cube sideways): refused; 2 cm off, on the cube 5 mm inside its edge: taken; at
    the edge along the jaw axis: taken (the pads close on it squarely); and a jaw over the
    6 mm gap between two blocks has one on each side: taken."""
    h = cube_map()

    def centred(h, row=ROW, col=COL, theta=0.0):
        return encloses_something(h, row, col, theta, 0.014, WS, PAD_W, both_sides=True)

    assert centred(h) and centred(h, row=ROW + 10) and centred(h, row=ROW - 10)
    assert encloses(h, row=ROW + 15, tip=0.014) and not centred(h, row=ROW + 15)
    assert not centred(h, row=ROW - 14) and not centred(h, row=ROW + 13)
    assert centred(h, col=COL + 12)  # 2.4 cm along the jaw axis
    # the jaw turned 90 deg (closing along y): along and across swap
    assert centred(h, row=ROW + 12, theta=math.pi / 2)
    assert not centred(h, col=COL + 15, theta=math.pi / 2)
    pair = np.zeros(WS.shape)
    box(pair, -0.05, 0.05, -0.053, -0.003, 0.05)
    box(pair, -0.05, 0.05, 0.003, 0.053, 0.05)
    assert centred(pair) and not centred(pair, row=ROW + 30)


def test_jaw_inside_an_open_cup_encloses_nothing():
    """A cup 8 cm across with 3 mm walls seen from above: its floor stands 4 mm high, so a
    jaw that fits inside it lands clear and closes on nothing; one on the wall does not."""
    h = np.zeros(WS.shape)
    box(h, -0.04, 0.04, -0.04, 0.04, 0.09)
    inside = np.zeros(WS.shape)
    box(inside, -0.037, 0.037, -0.037, 0.037, 1.0)
    h[inside > 0] = 0.004
    cup_floor_tip = 0.002
    w = clear_opening(h, ROW, COL, 0.0, cup_floor_tip, WS, MAX, 0.0, PAD_T, PAD_W)
    assert w is not None and w < 0.074 - 2 * PAD_T  # the pads fit inside the cup
    assert not encloses(h, tip=cup_floor_tip)
    assert encloses(h, tip=0.09 - 0.036, col=COL + 19)  # centred on the +x wall's rim


def cup_map(outer: float = 0.04, wall: float = 0.003, height: float = 0.08,
            floor: float = 0.004) -> np.ndarray:
    """A square open cup centred on the grasp point: walls ``wall`` thick around a floor."""
    h = np.zeros(WS.shape)
    box(h, -outer, outer, -outer, outer, height)
    inside = np.zeros(WS.shape)
    box(inside, -outer + wall, outer - wall, -outer + wall, outer - wall, 1.0)
    h[inside > 0] = floor
    return h


def test_straddle_opens_past_the_walls_around_a_cup_floor():
    """straddle: a jaw centred on a cup's floor (8 cm across, walls 8 cm high) takes the
    narrowest clear opening whose pads land outside the walls (8 cm + 2 pixels), plus the
    clearance for the fit; without it the pads fit inside; along x or along y alike."""
    h, tip = cup_map(), 0.002
    for theta in (0.0, math.pi / 2):
        inside = clear_opening(h, ROW, COL, theta, tip, WS, MAX, 0.0, PAD_T, PAD_W)
        across = clear_opening(h, ROW, COL, theta, tip, WS, MAX, 0.0, PAD_T, PAD_W,
                               straddle=True)
        assert inside < 0.074 - 2 * PAD_T
        assert 0.08 <= across <= 0.08 + 2 * 0.0045
        fitted = fit_grasp_opening(h, ROW, COL, theta, tip, WS, MAX, CLEAR, PAD_T, PAD_W,
                                   straddle=True)
        assert fitted == pytest.approx(min(across + 2 * CLEAR, MAX), abs=0.0045)
    assert surrounded(h, ROW, COL, 0.0, tip, WS, 0.041)
    assert not surrounded(h, ROW, COL, 0.0, tip, WS, 0.03)  # the walls lie further out
    assert walls_reach(h, ROW, COL, 0.0, tip, WS, MAX / 2) == pytest.approx(0.037, abs=0.0025)
    assert walls_reach(cube_map(), ROW, COL + 40, 0.0, tip, WS, MAX / 2) == math.inf


def test_straddle_leaves_solid_objects_gaps_and_tall_cups_alone():
    """straddle changes nothing where the centre line already encloses something (a cube),
    between two blocks with a gap (walls on two sides only), or in a cup whose walls stand
    higher above the fingertips than the finger bars reach (the housing would meet the rim)."""
    tip = 0.002
    pair = np.zeros(WS.shape)
    box(pair, -0.03, -0.01, -0.03, 0.03, 0.05)
    box(pair, 0.01, 0.03, -0.03, 0.03, 0.05)
    tall = cup_map(height=tip + FINGER_LENGTH + 0.006)
    for h, t in ((cube_map(), 0.014), (pair, tip), (tall, tip)):
        plain = clear_opening(h, ROW, COL, 0.0, t, WS, MAX, 0.0, PAD_T, PAD_W)
        assert clear_opening(h, ROW, COL, 0.0, t, WS, MAX, 0.0, PAD_T, PAD_W,
                             straddle=True) == plain
    assert not surrounded(pair, ROW, COL, 0.0, tip, WS, 0.05)
    assert surrounded(tall, ROW, COL, 0.0, tip, WS, 0.041)  # refused for its height alone
    with pytest.raises(ValueError, match="reach"):
        surrounded(pair, ROW, COL, 0.0, tip, WS, -0.01)


def turned_box(half: float, height: float, degrees: float, dy: float = 0.0) -> np.ndarray:
    """A square block ``2 * half`` across, turned by ``degrees``, centred ``dy`` m off the grasp
    point in y."""
    cx, cy = WS.pixel_to_xy(ROW, COL)
    xs = WS.x_min + (np.arange(WS.shape[1]) + 0.5) * WS.resolution - cx
    ys = WS.y_min + (np.arange(WS.shape[0]) + 0.5) * WS.resolution - cy - dy
    x, y = np.meshgrid(xs, ys)
    a = math.radians(degrees)
    u, v = x * math.cos(a) + y * math.sin(a), -x * math.sin(a) + y * math.cos(a)
    return np.where((abs(u) < half) & (abs(v) < half), height, 0.0)


def ring(radius: float, wall: float, height: float, dy: float) -> np.ndarray:
    """An open cup (round, floor 5 mm) centred ``dy`` m off the grasp point in y."""
    cx, cy = WS.pixel_to_xy(ROW, COL)
    xs = WS.x_min + (np.arange(WS.shape[1]) + 0.5) * WS.resolution - cx
    ys = WS.y_min + (np.arange(WS.shape[0]) + 0.5) * WS.resolution - cy - dy
    r = np.hypot(*np.meshgrid(xs, ys))
    return np.where(r < radius - wall, 0.005, np.where(r < radius, height, 0.0))


def test_a_jaw_laid_along_a_cup_wall_is_along_a_thin_wall_and_one_across_it_is_not():
    """On a round cup's 6 mm rim (grasp point 3 mm in from its outer face): the jaw along the
    rim (its tangent) lies along a thin wall, the jaw across it does not; nor does any jaw on a
    5 cm block, turned or not, nor one whose grasp point is the cup's floor (below the tips)."""
    for radius in (0.03, 0.0375, 0.05):
        cup = ring(radius, 0.006, 0.08, dy=-(radius - 0.003))
        assert along_thin_wall(cup, ROW, COL, 0.0, 0.044, WS, 0.01)
        assert not along_thin_wall(cup, ROW, COL, math.pi / 2, 0.044, WS, 0.01)
        assert not along_thin_wall(cup, ROW, COL, 0.0, 0.044, WS, 0.004)  # thicker than that
    for degrees in (0.0, 20.0, 45.0):
        for theta in (0.0, math.pi / 4, math.pi / 2):
            assert not along_thin_wall(turned_box(0.025, 0.05, degrees), ROW, COL, theta, 0.014,
                                       WS, 0.01)
    floor = ring(0.0375, 0.006, 0.08, dy=0.0)
    assert not along_thin_wall(floor, ROW, COL, 0.0, 0.002, WS, 0.01)
    rod = turned_box(0.004, 0.01, 0.0)  # an 8 mm square peg: as wide across as along
    assert not along_thin_wall(rod, ROW, COL, 0.0, 0.002, WS, 0.01)
    with pytest.raises(ValueError, match="thickness"):
        along_thin_wall(floor, ROW, COL, 0.0, 0.002, WS, 0.0)


def test_encloses_names_bad_geometry():
    with pytest.raises(ValueError, match="finger_width"):
        encloses_something(cube_map(), ROW, COL, 0.0, 0.0, WS, 0.0)
    with pytest.raises(ValueError, match="2-D"):
        encloses_something(np.zeros(3), ROW, COL, 0.0, 0.0, WS, PAD_W)

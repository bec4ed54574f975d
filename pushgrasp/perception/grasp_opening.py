"""How far to open the jaw for a grasp: the narrowest opening whose fingers land on free table.

The paper (and VPG) open the RG2 fully before every grasp, so each finger comes down 55 mm from
the grasp point whatever lies there; in clutter it lands on a neighbour, presses it and can
shove it aside or out of the workspace. ``primitives.grasp_opening=fit`` opens instead just wide
enough that both finger pads come down clear of everything the heightmap shows above the
fingertips' lowest point, plus a clearance, as a grasp planner's finger collision check does.

Geometry (heightmap frame, ``Workspace`` conventions): the jaw closes along ``(cos theta,
sin theta)`` = ``(d col, d row)``. A finger pad whose inner face is ``d`` from the grasp point
covers ``[d, d + thickness]`` along the jaw axis and ``width`` across it. A pad is *clear* when no
pixel under it stands more than ``tolerance`` above the fingertips at the bottom of the descent;
pixels outside the heightmap count as clear (nothing is known there). A jaw *encloses* something
when a pixel on its centre line between the pads stands more than ``tolerance`` above the
fingertips: a jaw centred on nothing (bare table, the floor of an open cup) rarely grasps.

A *hollow* object (an open cup, a bowl, a roll of tape) seen from above is a ring of walls
around a floor that stands below that limit: a jaw centred on it lands clear at once, inside the
walls, and closes on nothing, while the paper's fully open jaw straddles the walls and holds it
(docs/EXPERIMENTS.md section 26). With ``straddle``,
a grasp point that its centre line does not enclose but that walls *surround* (something above
the limit on each ray from it along and across the jaw) takes the narrowest clear opening past
those walls, if they stand no higher above the fingertips than the finger bars reach (taller,
and the housing comes down on the rim). ``along_thin_wall`` finds the opposite failure: a jaw
laid along a thin wall, whose pads meet the curving ring with their edges and slip.
"""

from __future__ import annotations

import math

import numpy as np

from pushgrasp.workspace import Workspace

BLOCKING_TOLERANCE = 0.005  # m: a pixel this little above the fingertips is not in the way
# m: the RG2's finger bars below its housing (hal.sim.model), the default of
# ``primitives.finger_length``, which the workcell passes: walls taller than this above the
# fingertips would meet the housing when the jaw straddles them
FINGER_LENGTH = 0.085


def _highest(height: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> float | None:
    """The highest of the sampled pixels that lie on the heightmap; None if none does."""
    inside = (rows >= 0) & (rows < height.shape[0]) & (cols >= 0) & (cols < height.shape[1])
    if not inside.any():
        return None
    return float(np.max(height[rows[inside], cols[inside]]))


def _samples(along: np.ndarray, finger_width: float, res: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """Sample offsets (pixels): ``along`` the jaw by the pad's width across it."""
    across = np.arange(-finger_width / 2, finger_width / 2 + 1e-9, res * 0.5) / res
    return np.meshgrid(along, across, indexing="ij")


def _jaw_axes(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """(d row, d col) unit vectors along the jaw (its closing direction) and across it."""
    ax = np.array([math.sin(theta), math.cos(theta)])
    return ax, np.array([ax[1], -ax[0]])


def _pixels(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.floor(points[:, 0]).astype(int), np.floor(points[:, 1]).astype(int)


def _high_along_ray(h: np.ndarray, centre: np.ndarray, direction: np.ndarray,
                    steps: np.ndarray, limit: float) -> np.ndarray:
    """For each step (pixels) out from ``centre`` along ``direction``: whether the pixel there
    stands above ``limit`` (pixels off the map: False)."""
    r, c = _pixels(centre + direction * steps[:, None])
    inside = (r >= 0) & (r < h.shape[0]) & (c >= 0) & (c < h.shape[1])
    high = np.zeros(len(steps), dtype=bool)
    high[inside] = h[r[inside], c[inside]] > limit
    return high


def _heightmap(height: np.ndarray, theta: float, tip_height: float) -> np.ndarray:
    """``height`` as a float array, after checking it and the jaw's angle and tip height."""
    h = np.asarray(height, dtype=np.float64)
    if h.ndim != 2:
        raise ValueError(f"height must be a 2-D heightmap, got shape {h.shape}")
    if not (math.isfinite(theta) and math.isfinite(tip_height)):
        raise ValueError(f"theta and tip_height must be finite, got {theta}, {tip_height}")
    return h


def fit_grasp_opening(height: np.ndarray, row: int, col: int, theta: float, tip_height: float,
                      workspace: Workspace, max_width: float, clearance: float,
                      finger_thickness: float, finger_width: float,
                      tolerance: float = BLOCKING_TOLERANCE, straddle: bool = False,
                      finger_length: float = FINGER_LENGTH) -> float:
    """Jaw opening (m) for a grasp at pixel ``(row, col)`` with the jaw along ``theta``.

    ``tip_height`` is the fingertips' height above the table at the bottom of the descent
    (``max(surface - grasp_depth, grasp_min_height)``). Returns ``2 * d``, where ``d`` is the
    smallest inner-face distance at which both pads are clear, moved out by up to ``clearance``
    while both stay clear; ``max_width`` if no opening up to it has both pads clear (the fully
    open jaw, the paper's grasp). ``straddle``: a point inside a hollow object's walls opens past
    them (module doc)."""
    width = clear_opening(height, row, col, theta, tip_height, workspace, max_width, clearance,
                          finger_thickness, finger_width, tolerance, straddle, finger_length)
    return float(max_width) if width is None else width


def clear_opening(height: np.ndarray, row: int, col: int, theta: float, tip_height: float,
                  workspace: Workspace, max_width: float, clearance: float,
                  finger_thickness: float, finger_width: float,
                  tolerance: float = BLOCKING_TOLERANCE, straddle: bool = False,
                  finger_length: float = FINGER_LENGTH) -> float | None:
    """:func:`fit_grasp_opening`'s opening, or None where no opening up to ``max_width`` lets
    both pads land clear (``primitives.grasp_landing=clear`` skips such grasps). ``straddle``: a
    grasp point inside a hollow object's walls takes the narrowest clear opening past them, when
    one exists and the walls are no taller than ``finger_length`` above the fingertips (module
    doc)."""
    h = _heightmap(height, theta, tip_height)
    for name, v in (("max_width", max_width), ("finger_thickness", finger_thickness),
                    ("finger_width", finger_width)):
        if not v > 0:
            raise ValueError(f"{name} must be > 0 m, got {v}")
    if clearance < 0:
        raise ValueError(f"clearance must be >= 0 m, got {clearance}")
    res = workspace.resolution
    ax, across = _jaw_axes(theta)
    aa, bb = _samples(np.arange(0.0, finger_thickness + 1e-9, res * 0.5) / res, finger_width,
                      res)  # one pad, from its inner face
    limit = float(tip_height) + tolerance
    centre = np.array([row + 0.5, col + 0.5])

    def clear(d: float) -> bool:
        for sign in (1.0, -1.0):
            off = sign * ax * (d / res + aa[..., None]) + across * bb[..., None]
            top = _highest(h, *_pixels(centre + off.reshape(-1, 2)))
            if top is not None and top > limit:  # pixels off the map count as clear
                return False
        return True

    steps = np.arange(0.0, max_width / 2 + 1e-9, res)
    first = next((d for d in steps if clear(d)), None)
    if first is None:
        return None
    d = first
    if straddle and not encloses_something(h, row, col, theta, tip_height, workspace,
                                           finger_width, tolerance):
        need = walls_reach(h, row, col, theta, tip_height, workspace, max_width / 2, tolerance)
        past = next((e for e in steps[steps > first] if e + 1e-9 * res >= need and clear(e)),
                    None)
        if past is not None:
            k = int(math.ceil(past / res))
            walls = h[max(row - k, 0):row + k + 1, max(col - k, 0):col + k + 1]
            if float(walls.max()) <= tip_height + finger_length:  # else the housing meets the rim
                d = past
    out = d
    for extra in np.arange(res, clearance + 1e-9, res):
        if d + extra > max_width / 2 or not clear(d + extra):
            break
        out = d + extra
    return float(min(max(2.0 * out, 2.0 * res), max_width))


def walls_reach(height: np.ndarray, row: int, col: int, theta: float, tip_height: float,
                workspace: Workspace, reach: float, tolerance: float = BLOCKING_TOLERANCE
                ) -> float:
    """How far (m) from the grasp point walls stand on all four rays along and across the jaw:
    the farthest of the four nearest pixels more than ``tolerance`` above ``tip_height``,
    looking out to ``reach``; ``inf`` where a ray meets none (pixels off the map count as
    nothing there)."""
    h = _heightmap(height, theta, tip_height)
    if not reach >= 0:
        raise ValueError(f"reach must be >= 0 m, got {reach}")
    res = workspace.resolution
    ax, across = _jaw_axes(theta)
    steps = np.arange(0.5, reach / res + 1e-9, 0.5)
    centre = np.array([row + 0.5, col + 0.5])
    limit = float(tip_height) + tolerance
    far = 0.0
    for u in (ax, -ax, across, -across):
        high = _high_along_ray(h, centre, u, steps, limit)
        if not high.any():
            return math.inf
        far = max(far, float(steps[np.argmax(high)]))
    return far * res


def surrounded(height: np.ndarray, row: int, col: int, theta: float, tip_height: float,
               workspace: Workspace, reach: float, tolerance: float = BLOCKING_TOLERANCE
               ) -> bool:
    """Whether walls surround the grasp point within ``reach`` m: on each of the four rays
    from it along and across the jaw, a heightmap pixel stands more than ``tolerance`` above
    ``tip_height`` (the walls of an open cup around its floor; the gap between two blocks is
    open along one ray). Pixels off the map count as nothing there."""
    return walls_reach(height, row, col, theta, tip_height, workspace, reach,
                       tolerance) <= reach + 1e-9 * workspace.resolution


def along_thin_wall(height: np.ndarray, row: int, col: int, theta: float, tip_height: float,
                    workspace: Workspace, thickness: float, reach: float = 0.055,
                    tolerance: float = BLOCKING_TOLERANCE) -> bool:
    """Whether the jaw lies along a thin wall: through the grasp point, what stands more than
    ``tolerance`` above ``tip_height`` runs at most ``thickness`` m across the jaw but farther
    along it (each run followed out to ``reach`` m either way). A jaw laid along a cup's 6 mm
    wall closes on the ring's curve with its pads' edges and slips (0 of 20 isolated such
    grasps held, five hollow shapes); one across the wall pinches it (20 of 20). False where the
    grasp point itself stands no higher than that (a floor, the table)."""
    h = _heightmap(height, theta, tip_height)
    if not (thickness > 0 and reach > 0):
        raise ValueError(f"thickness and reach must be > 0 m, got {thickness}, {reach}")
    res = workspace.resolution
    limit = float(tip_height) + tolerance
    centre = np.array([row + 0.5, col + 0.5])
    if not 0 <= row < h.shape[0] or not 0 <= col < h.shape[1] or not h[row, col] > limit:
        return False
    steps = np.arange(0.5, reach / res + 1e-9, 0.5)

    def run(u: np.ndarray) -> float:
        """Length (m) of the unbroken run of high pixels through the grasp point along +-u."""
        total = 0.0
        for sign in (1.0, -1.0):
            high = _high_along_ray(h, centre, sign * u, steps, limit)
            total += (len(steps) if high.all() else int(np.argmin(high))) * 0.5 * res
        return total

    ax, across = _jaw_axes(theta)
    wide = run(across)
    return wide <= thickness and run(ax) > wide


def encloses_something(height: np.ndarray, row: int, col: int, theta: float, tip_height: float,
                       workspace: Workspace, finger_width: float,
                       tolerance: float = BLOCKING_TOLERANCE, both_sides: bool = False) -> bool:
    """Whether a jaw at pixel ``(row, col)``, closing along ``theta``, comes down on
    something: a heightmap pixel on its centre line between the pads (through the grasp point,
    ``finger_width`` across the jaw, one pixel along it) more than ``tolerance`` above
    ``tip_height``. ``both_sides``: on each side of the grasp point across the jaw (the
    object spans the grasp point; one lying beside it, reached by the pad's edge only, is
    squeezed sideways out of the closing jaw).

    ``primitives.grasp_landing=enclosing`` skips grasps that land clear but close on nothing
    under their centre: the bare table beside an object (such grasps rely on dragging an
    object in from the side), the floor of an open cup; ``centred`` also skips grasps at an
    object's edge."""
    h = _heightmap(height, theta, tip_height)
    if not finger_width > 0:
        raise ValueError(f"finger_width must be > 0 m, got {finger_width}")
    ax, across = _jaw_axes(theta)
    aa, bb = _samples(np.array([-0.5, 0.0, 0.5]), finger_width, workspace.resolution)
    pts = np.array([row + 0.5, col + 0.5]) + ax * aa[..., None] + across * bb[..., None]
    sides = (bb < 0, bb > 0) if both_sides else (np.ones_like(bb, dtype=bool),)
    for side in sides:
        top = _highest(h, *_pixels(pts[side].reshape(-1, 2)))
        if top is None or not top > float(tip_height) + tolerance:
            return False
    return True

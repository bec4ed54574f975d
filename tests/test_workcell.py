"""The workcell turns pixels into base-frame targets, calls the primitives and tracks resets.

Unit tests run over recording fakes of the devices, primitives and scene (the oracle is the
workspace geometry, computed here by hand); ``test_workcell_in_simulation`` drives the real
MuJoCo world and primitives.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from pushgrasp.hal.interfaces import HardwareTimeout, OutOfWorkspace, ProtectiveStop
from pushgrasp.workcell import (
    RESET_EMPTY,
    RESET_FAULT,
    RESET_OUT,
    Action,
    Workcell,
    WorkcellConfig,
    view_geometry,
)
from pushgrasp.workspace import Workspace


class FakeDevice:
    def __init__(self):
        self.calls = []

    def connect(self):
        self.calls.append("connect")

    def disconnect(self):
        self.calls.append("disconnect")

    def open(self, width=None):
        self.calls.append("open")

    def read(self):
        return "frame"


class FakeScene:
    """A ``hal.interfaces.Scene`` that counts objects; ``out`` names those pushed out."""

    def __init__(self, n=3):
        self.n = n
        self.fault = None
        self.calls = []
        self.lift = 0
        self.out: list[str] = []

    def count_in_workspace(self):
        return self.n

    def in_workspace(self):
        return [f"object_{i}" for i in range(self.n)]

    def objects_out(self):
        return list(self.out)

    def watch_lifts(self):
        self.calls.append("watch")

    def lifted_since_watch(self):
        return []

    def remove(self, name):
        raise AssertionError("nothing is lifted out of the workspace in these tests")

    def remove_lifted(self):
        removed, self.lift = self.lift, 0
        self.n -= removed
        return removed

    def check_fault(self):
        return self.fault

    def recover(self):
        self.calls.append("recover")
        self.fault = None

    def reset(self, sampler, rng=None):
        assert isinstance(rng, np.random.Generator)
        if isinstance(sampler, int):
            self.calls.append(("reset", sampler))
        else:
            self.calls.append((type(sampler).__name__, sampler.n_objects))
        self.n = sampler if isinstance(sampler, int) else sampler.n_objects


def hm(height):
    return SimpleNamespace(color=np.zeros(height.shape + (3,), np.uint8), height=height)


def make_cell(scene=None, grasp_result=True, push_exc=None, grasp_exc=None, **cfg):
    calls = []

    def grasp(arm, gripper, x, y, z, theta, workspace, pcfg):
        calls.append(("grasp", x, y, z, theta))
        if grasp_exc:
            raise grasp_exc
        if scene is not None and grasp_result:
            scene.lift = 1
        return grasp_result

    def push(arm, gripper, x, y, z, theta, workspace, pcfg):
        calls.append(("push", x, y, z, theta))
        if push_exc:
            raise push_exc
        return None

    ws = Workspace()
    cell = Workcell(FakeDevice(), FakeDevice(), FakeDevice(), ws, primitive_cfg="pcfg",
                    cfg=WorkcellConfig(**cfg), scene=scene, seed=1,
                    heightmap_fn=lambda frame, w: hm(np.zeros(w.shape, np.float32)),
                    push_fn=push, grasp_fn=grasp)
    return cell, calls


def test_grasp_target_is_pixel_centre_surface_and_rotation():
    cell, calls = make_cell()
    height = np.zeros((224, 224), np.float32)
    height[100, 50] = 0.037
    out = cell.execute(Action("grasp", 9, 100, 50, 0.8), hm(height))
    x, y = -0.724 + 50.5 * 0.002, -0.224 + 100.5 * 0.002
    assert calls == [("grasp", pytest.approx(x), pytest.approx(y), pytest.approx(0.037),
                      pytest.approx(math.pi / 2))]
    assert out.executed and out.grasp_success and out.fault is None
    assert out.position == pytest.approx((x, y, 0.037)) and out.theta == pytest.approx(math.pi / 2)
    assert out.seconds >= 0


def test_push_height_is_max_under_finger_footprint_plus_margin():
    cell, calls = make_cell(push_height_margin=0.004)
    height = np.zeros((224, 224), np.float32)
    height[105, 55] = 0.05  # 5 px away: inside the 11 x 11 footprint of a 2 cm finger
    height[106, 60] = 0.09  # 6 rows / 10 cols away: outside
    out = cell.execute(Action("push", 18, 100, 50, 0.3), hm(height))
    assert calls[0][3] == pytest.approx(0.054)
    assert out.theta == pytest.approx(math.pi) and not out.grasp_success
    # the window is clipped at the heightmap border
    height[0, 0] = 0.02
    cell.execute(Action("push", 0, 0, 3, 0.3), hm(height))
    assert calls[1][3] == pytest.approx(0.024)


def test_refused_target_is_not_executed():
    cell, _ = make_cell(push_exc=OutOfWorkspace("end point outside"))
    out = cell.execute(Action("push", 0, 10, 10, 0.0), hm(np.zeros((224, 224), np.float32)))
    assert not out.executed and out.fault is None


def test_bad_action_names_the_field():
    cell, _ = make_cell()
    h = hm(np.zeros((224, 224), np.float32))
    with pytest.raises(ValueError, match="primitive"):
        cell.execute(Action("place", 0, 1, 1, 0.0), h)
    with pytest.raises(ValueError, match="rotation"):
        cell.execute(Action("grasp", 36, 1, 1, 0.0), h)
    with pytest.raises(ValueError, match="outside"):
        cell.execute(Action("grasp", 0, 224, 1, 0.0), h)


def test_sim_grasp_removes_object_and_reports_empty_workspace():
    scene = FakeScene(n=1)
    cell, _ = make_cell(scene=scene)
    cell.reset()
    assert scene.calls == [("reset", 10)] and cell.objects_left() == 10
    scene.n = 1
    assert cell.needs_reset() is None
    out = cell.execute(Action("grasp", 0, 5, 5, 1.0), hm(np.zeros((224, 224), np.float32)))
    assert out.grasp_success and out.removed == 1 and cell.objects_left() == 0
    assert scene.calls[-1] == "watch"  # the grasp was watched for lifted objects
    assert cell.needs_reset() == RESET_EMPTY


def test_sim_object_pushed_out_needs_reset():
    scene = FakeScene()
    cell, _ = make_cell(scene=scene)
    cell.reset(3)
    cell.execute(Action("push", 0, 5, 5, 1.0), hm(np.zeros((224, 224), np.float32)))
    assert cell.needs_reset() is None and cell.objects_pushed_out() == 0
    scene.n, scene.out = 2, ["object_2"]  # one object left the workspace without being grasped
    assert cell.needs_reset() == RESET_OUT and cell.objects_pushed_out() == 1
    scene.out = []
    assert cell.needs_reset() is None


def test_sim_fault_is_recovered_and_reported():
    scene = FakeScene()
    cell, _ = make_cell(scene=scene)
    cell.reset(3)
    scene.fault = "NaN in qpos"
    out = cell.execute(Action("grasp", 0, 5, 5, 1.0), hm(np.zeros((224, 224), np.float32)))
    assert "NaN" in out.fault and not out.grasp_success and "recover" in scene.calls
    assert cell.needs_reset() == RESET_FAULT
    cell.reset()
    assert cell.needs_reset() is None
    # a hardware error of a simulated device is a fault too
    cell2, _ = make_cell(scene=FakeScene(), grasp_exc=HardwareTimeout("arm did not settle"))
    out = cell2.execute(Action("grasp", 0, 5, 5, 1.0), hm(np.zeros((224, 224), np.float32)))
    assert "HardwareTimeout" in out.fault and cell2.needs_reset() == RESET_FAULT


def test_real_robot_hardware_error_propagates_and_empty_from_heightmap():
    cell, _ = make_cell(grasp_exc=ProtectiveStop("stopped"))
    with pytest.raises(ProtectiveStop):
        cell.execute(Action("grasp", 0, 5, 5, 1.0), hm(np.zeros((224, 224), np.float32)))
    assert cell.objects_left() is None
    cell._grasp_fn = lambda *a: True
    assert cell.execute(Action("grasp", 0, 5, 5, 1.0), hm(np.zeros((224, 224), np.float32)))
    assert cell.gripper.calls == ["open"]  # the grasped object is released at home
    height = np.zeros((224, 224), np.float32)
    cell._heightmap_fn = lambda frame, w: hm(height)
    cell.observe()
    assert cell.needs_reset() == RESET_EMPTY
    height[:20, :20] = 0.03  # 400 pixels above 2 cm
    cell.observe()
    assert cell.needs_reset() is None
    cell.reset()
    assert "open" in cell.gripper.calls
    asked = []
    cell._manual_reset = asked.append
    cell.reset(7)
    assert len(asked) == 1 and "7 objects" in asked[0]


def test_a_view_margin_widens_the_heightmap_and_keeps_targets_and_refusals_in_the_workspace():
    """workcell.view_margin_pixels: the heightmaps cover the workspace grown by that many pixels
    on every side (``view``); a pixel's target is the centre of that pixel of the view, the
    primitives still get the workspace itself (which refuses targets outside it), and the real
    robot's empty check counts only pixels inside the workspace."""
    m = 12
    cell, calls = make_cell(view_margin_pixels=m)
    assert cell.view.shape == (224 + 2 * m, 224 + 2 * m) and cell.workspace == Workspace()
    assert view_geometry(cell) == (248, m) and view_geometry(make_cell()[0]) == (224, 0)
    small = Workspace(x_max=-0.596, y_max=-0.096)  # 64 x 64: a stand-in with a workspace only
    assert view_geometry(SimpleNamespace(workspace=small)) == (64, 0)
    assert view_geometry(object(), default_size=32) == (32, 0)
    seen = []
    cell._heightmap_fn = lambda frame, w: seen.append(w) or hm(np.zeros(w.shape, np.float32))
    assert cell.observe().height.shape == (248, 248) and seen == [cell.view]
    height = np.zeros((248, 248), np.float32)
    cell.execute(Action("grasp", 0, m, m + 50, 0.8), hm(height))
    # view pixel (m, m + 50) is workspace pixel (0, 50)
    assert calls[0][1:3] == (pytest.approx(-0.724 + 50.5 * 0.002), pytest.approx(-0.224 + 0.001))
    used = []
    cell._grasp_fn = lambda arm, g, x, y, z, th, workspace, pcfg: used.append(workspace) or True
    cell.execute(Action("grasp", 0, m, m, 0.8), hm(height))
    assert used == [Workspace()]
    height[:m, :] = 0.05  # 248 * 12 pixels of objects, all in the margin outside the workspace
    cell._heightmap_fn = lambda frame, w: hm(height)
    cell.observe()
    assert cell.needs_reset() == RESET_EMPTY
    height[m:m + 20, m:m + 20] = 0.05  # 400 inside
    cell.observe()
    assert cell.needs_reset() is None
    for bad in (-1, 2.5, True, 65):
        with pytest.raises(ValueError, match="view_margin_pixels"):
            WorkcellConfig(view_margin_pixels=bad)


def test_reset_hands_the_scene_its_sampler_resized_to_the_count_asked_for():
    """A random sampler is resized to ``reset(n)``'s count (the trainer's), a test case places
    its own objects whatever the count; ``testcase`` swaps in another case (as evaluation's
    jitter does); without a sampler the scene drops that many training blocks."""
    from pushgrasp.hal.sim.objects import ObjectSpec
    from pushgrasp.hal.sim.samplers import BorderDrop, TestCase

    scene = FakeScene()
    cell, _ = make_cell(scene=scene)
    cell.reset(4)
    assert scene.calls[-1] == ("reset", 4)
    with pytest.raises(ValueError, match="no scene sampler"):
        cell.testcase = []
    cell.sampler = BorderDrop(26, border_share=0.3)
    assert cell.testcase is None
    cell.reset(12)
    assert scene.calls[-1] == ("BorderDrop", 12) and cell.sampler.n_objects == 26
    a = ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025))
    b = ObjectSpec("cube", (0.0, 1.0, 0.0), (-0.4, 0.0, 0.025))
    cell.sampler = TestCase((a,))
    cell.testcase = [a, b]
    assert cell.sampler == TestCase((a, b)) and cell.testcase == [a, b]
    cell.reset(7)
    assert scene.calls[-1] == ("TestCase", 2) and cell.objects_left() == 2


def test_context_manager_connects_all_devices():
    cell, _ = make_cell()
    with cell:
        pass
    assert cell.arm.calls == ["connect", "disconnect"] and cell.camera.calls[0] == "connect"


def test_config_validates():
    with pytest.raises(ValueError, match="push_finger_width"):
        WorkcellConfig(push_finger_width=-1.0)
    with pytest.raises(ValueError, match="n_objects"):
        Workcell(None, None, None, Workspace(), None, n_objects=0)


def test_workcell_in_simulation():
    """The real MuJoCo world and primitives: grasp an isolated cube, push one along theta."""
    from pushgrasp.control.config import PrimitiveConfig
    from pushgrasp.hal.sim import SimWorld
    from pushgrasp.hal.sim.config import SimConfig
    from pushgrasp.hal.sim.objects import ObjectSpec
    from pushgrasp.hal.sim.samplers import TestCase

    world = SimWorld(SimConfig(), seed=0)
    cube = ObjectSpec("cube", (0.9, 0.2, 0.2), (-0.5, 0.05, 0.03))
    cell = Workcell.from_world(world, PrimitiveConfig(), sampler=TestCase((cube,)))
    cell.reset()
    assert cell.objects_left() == 1 and cell.needs_reset() is None
    hm_ = cell.observe()
    r, c = world.workspace.xy_to_pixel(-0.5, 0.05)
    assert hm_.height[r, c] == pytest.approx(0.05, abs=0.003)  # top of the 5 cm cube
    out = cell.execute(Action("grasp", 0, r, c, 1.0), hm_)
    assert out.executed and out.grasp_success and out.fault is None
    assert out.position[2] == pytest.approx(0.05, abs=0.003)
    assert cell.objects_left() == 0 and cell.needs_reset() == RESET_EMPTY
    assert world.gripper.width() > 0.09  # released after the object was removed

    for rotation, direction in ((0, np.array([1.0, 0.0])), (9, np.array([0.0, 1.0]))):
        cell.reset()
        start = np.array([-0.5, 0.05]) - 0.06 * direction  # 6 cm before the cube centre
        r, c = world.workspace.xy_to_pixel(*start)
        before = next(iter(world.scene.object_poses().values()))[:2, 3].copy()
        out = cell.execute(Action("push", rotation, r, c, 1.0), cell.observe())
        assert out.executed and not out.grasp_success
        moved = next(iter(world.scene.object_poses().values()))[:2, 3] - before
        assert moved @ direction > 0.03, (rotation, moved)  # along theta
        assert abs(moved @ np.array([-direction[1], direction[0]])) < 0.02  # not sideways

    # a grasp target above the workspace ceiling is refused, nothing moves
    cell.reset()
    tall = SimpleNamespace(color=np.zeros((224, 224, 3), np.uint8),
                           height=np.full((224, 224), 0.5, np.float32))
    q0 = world.arm.joint_positions().copy()
    out = cell.execute(Action("grasp", 0, 100, 100, 1.0), tall)
    assert not out.executed and not out.grasp_success
    assert np.allclose(world.arm.joint_positions(), q0, atol=1e-3)


def test_object_dropped_on_the_way_home_counts_as_removed():
    """A grasp lifts the cube, which then slips out at the home pose (outside the workspace):
    it counts as removed by the grasp, never as pushed out. One dropped above the workspace
    falls back inside and stays in the scene."""
    from pushgrasp.control.config import PrimitiveConfig
    from pushgrasp.control.primitives import grasp
    from pushgrasp.hal.sim import SimWorld
    from pushgrasp.hal.sim.config import SimConfig
    from pushgrasp.hal.sim.objects import ObjectSpec
    from pushgrasp.hal.sim.samplers import TestCase

    world = SimWorld(SimConfig(), seed=0)
    cube = ObjectSpec("cube", (0.9, 0.2, 0.2), (-0.5, 0.05, 0.025))

    def slipping_grasp(arm, gripper, x, y, z, theta, workspace, cfg):
        ok = grasp(arm, gripper, x, y, z, theta, workspace, cfg)
        gripper.open()  # the object slips out at home, beside the robot base
        world.step(500)  # 1 s: it lands on the table
        return ok

    cell = Workcell.from_world(world, PrimitiveConfig(), sampler=TestCase((cube,)),
                               grasp_fn=slipping_grasp)
    cell.reset()
    hm_ = cell.observe()
    r, c = world.workspace.xy_to_pixel(-0.5, 0.05)
    out = cell.execute(Action("grasp", 0, r, c, 1.0), hm_)
    assert out.grasp_success and out.removed == 1
    assert cell.objects_left() == 0 and cell.objects_pushed_out() == 0
    assert cell.needs_reset() == RESET_EMPTY  # not "object out of workspace"

    def drop_over_workspace(arm, gripper, x, y, z, theta, workspace, cfg):
        cfg = PrimitiveConfig(return_home=False)
        ok = grasp(arm, gripper, x, y, z, theta, workspace, cfg)
        gripper.open()  # above the grasp point: the cube falls back into the workspace
        world.step(500)
        return ok

    cell._grasp_fn = drop_over_workspace
    cell.reset()
    out = cell.execute(Action("grasp", 0, r, c, 1.0), cell.observe())
    assert out.removed == 0 and cell.objects_left() == 1 and cell.needs_reset() is None


def test_in_workspace_ignores_objects_above_the_ceiling_or_below_the_table():
    from pushgrasp.hal.sim import SimWorld
    from pushgrasp.hal.sim.config import SimConfig
    from pushgrasp.hal.sim.objects import ObjectSpec

    world = SimWorld(SimConfig(), seed=0)
    ws = world.workspace
    world.scene.place([ObjectSpec("cube", (0.9, 0.2, 0.2), (-0.5, 0.05, 0.025)),
                       ObjectSpec("cube", (0.2, 0.9, 0.2), (-0.5, -0.1, 0.025))])
    assert world.scene.count_in_workspace() == 2
    a, b = world.scene.objects[0], world.scene.objects[1]
    world.data.qpos[a.qpos_adr + 2] = ws.z_table + ws.z_max + 0.05  # thrown above the ceiling
    world.data.qpos[b.qpos_adr + 2] = ws.z_table - 0.05  # fell through the table
    assert world.scene.in_workspace() == []
    assert sorted(world.scene.objects_out()) == [a.name, b.name]


def test_fitted_grasp_opening_reaches_the_primitive():
    """primitives.grasp_opening=fit: the grasp gets the narrowest clear opening of its pixel
    (a 5 cm cube with 1 cm clearance each side: 7 cm); "full" passes the config untouched."""
    from pushgrasp.control.config import PrimitiveConfig

    seen, outcomes = [], []
    ws = Workspace()
    height = np.zeros(ws.shape, np.float32)
    height[100:125, 100:125] = 0.05  # a 5 cm cube, rows and columns 100-124
    gripper = FakeDevice()
    gripper.max_width = 0.11
    for opening in ("fit", "full"):
        pcfg = PrimitiveConfig(grasp_opening=opening)
        cell = Workcell(FakeDevice(), gripper, FakeDevice(), ws, pcfg,
                        grasp_fn=lambda *a: seen.append(a[-1]) or True,
                        heightmap_fn=lambda frame, w: hm(height))
        outcomes.append(cell.execute(Action("grasp", 0, 112, 112, 0.0), hm(height)))
    assert seen[0].grasp_width == pytest.approx(0.07, abs=0.0045)
    assert outcomes[0].grasp_opening == seen[0].grasp_width and outcomes[1].grasp_opening is None
    assert seen[1].grasp_opening == "full" and seen[1].grasp_width is None


def test_landing_check_accepts_only_grasps_whose_pads_land_clear():
    """A 5 cm cube with blocks tight against its +-x faces: a jaw along x (rotation 0) has no
    clear landing, a jaw along y (rotation 9, 90 deg) has; grasp_landing=any gives no check."""
    from pushgrasp.control.config import PrimitiveConfig

    ws = Workspace()
    height = np.zeros(ws.shape, np.float32)
    height[100:125, 100:125] = 0.05  # the cube (rows 100-124 follow y, columns follow x)
    height[100:125, 60:100] = 0.05  # a block against its -x face
    height[100:125, 125:165] = 0.05  # and one against its +x face
    gripper = FakeDevice()
    gripper.max_width = 0.11
    clear = Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                     PrimitiveConfig(grasp_landing="clear")).landing_check(height)
    assert clear(0, 112, 112) is False and clear(9, 112, 112) is True
    assert Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                    PrimitiveConfig()).landing_check(height) is None


def test_enclosing_landing_check_also_refuses_a_jaw_that_closes_on_nothing():
    """grasp_landing=enclosing: bare table 6 cm from a lone cube lands clear ("clear" takes
    it) but encloses nothing; the cube itself is accepted by both."""
    from pushgrasp.control.config import PrimitiveConfig

    ws = Workspace()
    height = np.zeros(ws.shape, np.float32)
    height[100:125, 100:125] = 0.05
    gripper = FakeDevice()
    gripper.max_width = 0.11
    checks = {mode: Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                             PrimitiveConfig(grasp_landing=mode)).landing_check(height)
              for mode in ("clear", "enclosing")}
    assert checks["clear"](0, 112, 112) and checks["enclosing"](0, 112, 112)
    assert checks["clear"](0, 112, 160) and not checks["enclosing"](0, 112, 160)
    # grasp_landing=centred: 3 cm beside the cube across the jaw (rows follow y; rotation 0
    # closes along x) only the pad's edge reaches it: "enclosing" takes it, "centred" does not
    centred = Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                       PrimitiveConfig(grasp_landing="centred")).landing_check(height)
    assert centred(0, 112, 112) and checks["enclosing"](0, 127, 112)
    assert not centred(0, 127, 112) and not centred(0, 112, 160)


def test_straddle_lets_the_landing_check_take_a_cup_by_its_outside():
    """primitives.grasp_straddle: a jaw centred on an open cup's floor (8 cm across, walls 6 cm
    high, floor 5 mm) is refused by "enclosing" and "centred" (it would close on the floor);
    with the option both take it, and the fitted opening straddles the walls (8 cm + 2 x 1 cm
    clearance, capped at the RG2's 11 cm)."""
    from pushgrasp.control.config import PrimitiveConfig

    ws = Workspace()
    height = np.zeros(ws.shape, np.float32)
    height[92:132, 92:132] = 0.06
    height[95:129, 95:129] = 0.005  # the floor inside 3 mm walls
    gripper = FakeDevice()
    gripper.max_width = 0.11
    for mode in ("enclosing", "centred"):
        for straddle in (False, True):
            check = Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                             PrimitiveConfig(grasp_landing=mode, grasp_straddle=straddle)
                             ).landing_check(height)
            assert check(0, 112, 112) is straddle and check(9, 112, 112) is straddle
    seen = []
    cell = Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                    PrimitiveConfig(grasp_opening="fit", grasp_straddle=True),
                    grasp_fn=lambda *a: seen.append(a[-1]) or True,
                    heightmap_fn=lambda frame, w: hm(height))
    cell.execute(Action("grasp", 0, 112, 112, 0.0), hm(height))
    assert seen[0].grasp_width == pytest.approx(0.10, abs=0.0045)
    # primitives.finger_length reaches the check: bars shorter than the 6 cm walls (above the
    # 2 mm fingertips) would bring the housing down on the rim, so no straddle
    short = Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                     PrimitiveConfig(grasp_landing="enclosing", grasp_straddle=True,
                                     finger_length=0.05)).landing_check(height)
    assert short(0, 112, 112) is False
    with pytest.raises(ValueError, match="grasp_straddle"):
        PrimitiveConfig(grasp_straddle="yes")
    with pytest.raises(ValueError, match="finger_length"):
        PrimitiveConfig(finger_length=0.0)


def test_wall_check_skips_a_jaw_laid_along_a_cup_wall():
    """primitives.grasp_wall_thickness=0.01: on the rim of a round cup (walls 6 mm, 8 cm high),
    a jaw across the wall (radial) is taken, one along it (tangential: the pads meet the
    curving ring with their edges) is skipped; without the option "enclosing" takes both."""
    from pushgrasp.control.config import PrimitiveConfig

    ws = Workspace()
    cx, cy = ws.pixel_to_xy(112, 112)
    xs = ws.x_min + (np.arange(ws.shape[1]) + 0.5) * ws.resolution
    ys = ws.y_min + (np.arange(ws.shape[0]) + 0.5) * ws.resolution
    r = np.hypot(*np.meshgrid(xs - cx, ys - (cy - 0.0345)))  # the rim passes the grasp pixel
    height = np.where(r < 0.0315, 0.005, np.where(r < 0.0375, 0.08, 0.0)).astype(np.float32)
    gripper = FakeDevice()
    gripper.max_width = 0.11
    checks = {wall: Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                             PrimitiveConfig(grasp_landing="enclosing", grasp_wall_thickness=wall)
                             ).landing_check(height) for wall in (None, 0.01)}
    along, across = 0, 9  # rotation 0 closes along x (the wall's tangent), 9 along y
    assert checks[None](along, 112, 112) and checks[None](across, 112, 112)
    assert not checks[0.01](along, 112, 112) and checks[0.01](across, 112, 112)
    for bad in ({"grasp_wall_thickness": 0.0}, {"grasp_wall_thickness": "x"}):
        with pytest.raises(ValueError, match="grasp_wall_thickness"):
            PrimitiveConfig(grasp_landing="enclosing", **bad)
    with pytest.raises(ValueError, match="grasp_landing"):
        PrimitiveConfig(grasp_wall_thickness=0.01)  # no landing check: it would change nothing
    with pytest.raises(ValueError, match="grasp_landing"):
        PrimitiveConfig(grasp_straddle=True)


def test_landing_rule_pickles_and_checks_as_the_workcell_does():
    """Workcell.landing_rule: plain data that survives pickling (the Ape-X learner gets it from
    an actor) and, on a heightmap, accepts exactly the grasps the workcell's check accepts."""
    import pickle

    from pushgrasp.control.config import PrimitiveConfig
    from pushgrasp.workcell import GraspLanding

    ws = Workspace()
    rng = np.random.default_rng(4)
    height = np.zeros(ws.shape, np.float32)
    for r, c in rng.integers(20, 200, size=(12, 2)):
        height[r:r + 20, c:c + 20] = rng.uniform(0.02, 0.06)
    gripper = FakeDevice()
    gripper.max_width = 0.11
    cell = Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                    PrimitiveConfig(grasp_landing="enclosing", grasp_width=0.06))
    rule = pickle.loads(pickle.dumps(cell.landing_rule()))
    assert isinstance(rule, GraspLanding) and rule == cell.landing_rule()
    assert rule.mode == "enclosing" and rule.max_width == 0.11
    mine, theirs = rule(height), cell.landing_check(height)
    trials = [tuple(int(v) for v in t) for t in zip(rng.integers(36, size=400),
                                                     rng.integers(224, size=400),
                                                     rng.integers(224, size=400), strict=True)]
    verdicts = [mine(*t) for t in trials]
    assert verdicts == [theirs(*t) for t in trials]
    assert 0 < sum(verdicts) < len(verdicts)  # both kinds occur: the comparison means something
    assert Workcell(FakeDevice(), gripper, FakeDevice(), ws,
                    PrimitiveConfig()).landing_rule() is None


def test_action_listeners_hear_each_action_before_and_after():
    """``action_listeners`` are called with ``(action, None)`` before the primitive runs and
    ``(action, outcome)`` once it is over (after the scene has taken out what a grasp lifted)."""
    scene = FakeScene(n=2)
    cell, calls = make_cell(scene=scene)
    heard = []
    cell.action_listeners.append(
        lambda action, outcome: heard.append((action.primitive, len(calls), scene.n,
                                              outcome and outcome.removed)))
    h = hm(np.zeros((224, 224), np.float32))
    cell.execute(Action("grasp", 0, 5, 5, 1.0), h)
    cell.execute(Action("push", 0, 5, 5, 1.0), h)
    assert heard == [("grasp", 0, 2, None), ("grasp", 1, 1, 1),
                     ("push", 1, 1, None), ("push", 2, 1, 0)]


class StallingCamera(FakeDevice):
    """A camera whose next ``fails`` reads raise ``HardwareTimeout`` (a stopped stream)."""

    def __init__(self, fails=0):
        super().__init__()
        self.fails = fails

    def read(self):
        self.calls.append("read")
        if self.fails > 0:
            self.fails -= 1
            raise HardwareTimeout("no frame within 1000 ms")
        return "frame"


def test_a_camera_error_after_an_action_faults_it_once_recovers_and_restarts_the_camera():
    scene = FakeScene()
    cell, _ = make_cell(scene=scene)
    cell.camera = StallingCamera()
    cell.reset(3)
    out = cell.execute(Action("push", 0, 5, 5, 1.0), hm(np.zeros((224, 224), np.float32)))
    assert out.fault is None and not out.unobserved
    cell.camera.fails = 2  # the read after the action and the first restart's read fail
    cell.observe()
    assert out.fault == "HardwareTimeout: no frame within 1000 ms" and out.unobserved
    assert cell.needs_reset() == RESET_FAULT and scene.calls.count("recover") == 1
    assert cell.camera.calls == ["read", "disconnect", "connect", "read",
                                 "disconnect", "connect", "read"]
    cell.camera.fails = 1
    cell.observe()  # the action is faulted once: a later error has no action left to fault
    assert scene.calls.count("recover") == 1
    # an action already faulted keeps its own reason
    cell.reset()
    cell._grasp_fn = lambda *a: (_ for _ in ()).throw(HardwareTimeout("arm did not settle"))
    out = cell.execute(Action("grasp", 0, 5, 5, 1.0), hm(np.zeros((224, 224), np.float32)))
    cell.camera.fails = 1
    cell.observe()
    assert out.fault == "HardwareTimeout: arm did not settle" and out.unobserved


def test_a_camera_error_right_after_a_reset_only_restarts_the_camera():
    scene = FakeScene()
    cell, _ = make_cell(scene=scene)
    cell.camera = StallingCamera(fails=1)
    cell.reset(3)
    cell.observe()
    assert cell.needs_reset() is None and "recover" not in scene.calls
    assert cell.camera.calls == ["read", "disconnect", "connect", "read"]


def test_a_camera_that_stays_dark_is_raised_in_simulation_and_asks_the_operator_on_a_robot():
    cell, _ = make_cell(scene=FakeScene())
    cell.camera = StallingCamera(fails=99)
    with pytest.raises(HardwareTimeout, match="no frame"):
        cell.observe()
    assert cell.camera.calls.count("connect") == 3  # CAMERA_RESTARTS
    robot, _ = make_cell()  # the real robot without an operator: raised as well
    robot.camera = StallingCamera(fails=99)
    with pytest.raises(HardwareTimeout):
        robot.observe()
    asked = []
    robot._manual_reset = asked.append
    robot.camera.fails = 4  # the first read and 3 restarts fail; after the operator: a frame
    robot.observe()
    assert len(asked) == 1 and "camera gives no frame" in asked[0] and "HardwareTimeout" in asked[0]
    assert robot.camera.calls.count("connect") == 3 + 4

"""The scene manager: drops that settle, determinism, explicit placement, removal, faults."""

import copy
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pushgrasp.hal.sim import SimConfig, SimWorld  # noqa: E402
from pushgrasp.hal.sim.objects import ObjectSpec  # noqa: E402


def _contacts_of_objects(world):
    """Deepest penetration (m) and the names of the objects touching anything, from a copy of
    the state in a model with sleeping off (sleeping islands skip collision detection)."""
    m = copy.deepcopy(world.model)
    m.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    d = mujoco.MjData(m)
    d.qpos[:] = world.data.qpos
    mujoco.mj_forward(m, d)
    bodies = {o.body_id: o.name for o in world.scene.live_objects()}
    touching = set()
    deepest = 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        deepest = min(deepest, c.dist)
        for g in (c.geom1, c.geom2):
            b = m.geom_bodyid[g]
            if b in bodies:
                touching.add(bodies[b])
    return deepest, touching


def _assert_resting_on_table(world, n):
    scene = world.scene
    assert len(scene.live_objects()) == n
    assert scene.settled, f"not settled after {scene.settle_time:.2f} s"
    cfg = world.cfg.scene
    (cx, cy), (sx, sy) = cfg.table_center, cfg.table_size
    centres = np.array([p[:3, 3] for p in scene.object_poses().values()])
    assert np.all(np.abs(centres[:, 0] - cx) < sx / 2)
    assert np.all(np.abs(centres[:, 1] - cy) < sy / 2)
    assert np.all(centres[:, 2] > 0.0) and np.all(centres[:, 2] < 0.2)
    deepest, touching = _contacts_of_objects(world)
    assert deepest > -0.003, f"objects overlap by {-deepest * 1000:.1f} mm"
    assert touching == set(scene.object_poses()), "an object hovers"
    # and keeps still: over 0.5 s more, no object moves faster than 1 mm/s on average (every
    # point of it: displacement + rotation angle x bounding radius)
    assert scene.window_speeds(0.5).max() < 0.001
    assert scene.check_fault() is None


@pytest.mark.parametrize("n", [10, 26])
def test_dropped_objects_settle_on_the_table(n):
    world = SimWorld(SimConfig(), seed=11)
    world.scene.reset(n)
    _assert_resting_on_table(world, n)
    # objects that bounced off the workspace were dropped again (VPG): all are over it
    assert world.scene.count_in_workspace() == n
    assert world.scene.objects_out() == []


def test_dropped_objects_settle_without_sleeping_too():
    """The same with MuJoCo's island sleeping off: the objects really stop, not just sleep."""
    cfg = SimConfig()
    cfg.physics.sleep = False
    world = SimWorld(cfg, seed=12)
    world.scene.reset(10)
    _assert_resting_on_table(world, 10)


def test_same_seed_same_scene_bit_for_bit():
    a = SimWorld(SimConfig(), seed=3)
    b = SimWorld(SimConfig(), seed=3)
    c = SimWorld(SimConfig(), seed=4)
    for w in (a, b, c):
        w.scene.reset(10)
    pa, pb, pc = (w.scene.object_poses() for w in (a, b, c))
    assert list(pa) == list(pb)
    assert all(np.array_equal(pa[k], pb[k]) for k in pa)
    assert [o.spec for o in a.scene.objects] == [o.spec for o in b.scene.objects]
    assert not all(np.array_equal(pa[k], pc[k]) for k in pa)
    # and the same sequence of resets continues identically
    a.scene.reset(5)
    b.scene.reset(5)
    assert np.array_equal(a.data.qpos, b.data.qpos)
    assert np.array_equal(a.camera.read().depth, b.camera.read().depth)


def test_place_puts_objects_where_the_specs_say():
    world = SimWorld(SimConfig(), seed=0)
    specs = [ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025)),
             ObjectSpec("cuboid", (0.0, 1.0, 0.0), (-0.6, 0.1, 0.0125), (0.0, 0.0, 0.7))]
    world.scene.place(specs)
    poses = list(world.scene.object_poses().values())
    for spec, T in zip(specs, poses, strict=True):
        assert np.linalg.norm(T[:3, 3] - np.array(spec.position)) < 0.002
        assert np.allclose(T[:3, :3], spec.rotation, atol=0.01)
    assert world.scene.count_in_workspace() == 2


def test_remove_lifted_parks_only_the_lifted_object():
    world = SimWorld(SimConfig(), seed=0)
    world.scene.place([ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025)),
                       ObjectSpec("cube", (0.0, 0.0, 1.0), (-0.4, 0.1, 0.025))])
    o = world.scene.objects[0]
    world.data.qpos[o.qpos_adr + 2] = 0.25  # as if a grasp had lifted it
    assert world.scene.remove_lifted() == 1
    assert list(world.scene.object_poses()) == ["object_1"]
    assert world.scene.count_in_workspace() == 1
    world.step(500)  # the parked object stays put and out of the way
    assert world.scene.check_fault() is None
    assert world.scene.remove_lifted() == 0
    assert world.scene.count_in_workspace() == 1


def test_object_pushed_out_of_the_workspace_is_reported():
    world = SimWorld(SimConfig(), seed=0)
    world.scene.place([ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025)),
                       ObjectSpec("cube", (0.0, 0.0, 1.0), (-0.4, 0.1, 0.025))])
    world.data.qpos[world.scene.objects[1].qpos_adr] = -0.9  # beyond x_min = -0.724
    world.scene.settle()
    assert world.scene.objects_out() == ["object_1"]
    assert world.scene.count_in_workspace() == 1


def test_injected_nan_is_detected_and_recovered_by_a_scene_reset():
    world = SimWorld(SimConfig(), seed=2)
    world.scene.reset(10)
    assert world.scene.check_fault() is None
    o = world.scene.objects[4]
    world.data.qvel[o.dof_adr + 2] = np.nan
    fault = world.scene.check_fault()
    assert fault is not None and "NaN" in fault
    assert world.scene.recover() == fault
    assert world.scene.check_fault() is None
    assert len(world.scene.live_objects()) == 10 and world.scene.settled
    assert world.scene.last_fault == fault


def test_recovery_rebuilds_a_scene_of_the_same_kind():
    """A fault in a packed or held-out-shape scene is recovered with a new scene made the same
    way (the same layout and shapes), not with a drop of training blocks."""
    from pushgrasp.hal.sim.samplers import PackedGrid, RandomDrop
    from pushgrasp.hal.sim.shapes import SHAPE_SETS

    world = SimWorld(SimConfig(), seed=3)
    world.scene.reset(PackedGrid(6))
    world.data.qvel[world.scene.objects[0].dof_adr] = np.nan
    assert world.scene.recover() is not None
    specs = [o.spec for o in world.scene.objects]
    # placed, not dropped: every block starts 1 mm above the table at its resting pose
    assert len(specs) == 6 and all(s.position[2] < 0.06 and s.euler[:2] == (0.0, 0.0)
                                   for s in specs)
    heldout = SHAPE_SETS["heldout"]
    world.scene.reset(RandomDrop(4, shapes=heldout, resting=True))
    world.data.qvel[world.scene.objects[1].dof_adr] = np.nan
    world.scene.recover()
    assert len(world.scene.objects) == 4
    assert all(o.spec.shape in heldout for o in world.scene.objects)


def test_nan_stepped_through_is_still_detected():
    """MuJoCo silently resets a diverged state when stepped; the scene still notices."""
    world = SimWorld(SimConfig(), seed=2)
    world.scene.reset(3)
    world.data.qvel[world.scene.objects[0].dof_adr] = np.nan
    world.step(2)
    assert np.all(np.isfinite(world.data.qvel))
    fault = world.scene.check_fault()
    assert fault is not None and "diverged" in fault
    world.scene.recover()
    assert world.scene.check_fault() is None


def test_deep_penetration_and_exploding_velocity_are_faults():
    world = SimWorld(SimConfig(), seed=0)
    world.scene.place([ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025)),
                       ObjectSpec("cube", (0.0, 0.0, 1.0), (-0.4, 0.1, 0.025))])
    a, b = world.scene.objects
    world.data.qpos[b.qpos_adr:b.qpos_adr + 3] = world.data.qpos[a.qpos_adr:a.qpos_adr + 3]
    world.data.qpos[b.qpos_adr] += 0.01
    mujoco.mj_forward(world.model, world.data)
    assert "penetration" in world.scene.check_fault()
    world.scene.recover()
    world.data.qvel[world.scene.objects[0].dof_adr] = 50.0
    assert "exploding" in world.scene.check_fault()


def test_bad_input_names_the_problem():
    world = SimWorld(SimConfig(), seed=0)
    with pytest.raises(ValueError, match="n_objects"):
        world.scene.reset(-1)
    with pytest.raises(KeyError, match="object_7"):
        world.scene.remove("object_7")


def test_a_mujoco_fatal_error_becomes_a_recoverable_fault(monkeypatch):
    from pushgrasp.hal.sim.model import SimulationFault

    world = SimWorld(SimConfig(), seed=2)
    world.scene.reset(3)

    def broken(m, d):
        raise mujoco.FatalError("mju_makeFrame: xaxis of contact frame undefined")

    monkeypatch.setattr(mujoco, "mj_step2", broken)
    with pytest.raises(SimulationFault, match="contact frame"):
        world.step(1)
    assert "contact frame" in world.scene.check_fault()
    monkeypatch.undo()
    world.scene.recover()
    assert world.scene.check_fault() is None and len(world.scene.live_objects()) == 3


def test_a_fault_while_the_drop_settles_drops_the_scene_again(monkeypatch):
    """A block landing hard on the pile can overlap another past ``fault_penetration`` for a
    step; the settle stops there with objects still falling. ``reset`` must not hand such a
    scene to the first action: it drops again until a settle ends without a fault."""
    from pushgrasp.hal.sim.scene import Scene

    w = SimWorld(SimConfig(), seed=0)
    real = Scene.check_fault
    calls = {"faults_left": 1, "builds": 0}

    def check_fault(self):
        if calls["faults_left"] and self.world.data.time > 0.05:
            calls["faults_left"] -= 1
            return "deep penetration: object_1_0 and object_0_0 overlap by 42.0 mm"
        return real(self)

    real_build = Scene._build

    def build(self, *args, **kwargs):
        calls["builds"] += 1
        return real_build(self, *args, **kwargs)

    monkeypatch.setattr(Scene, "check_fault", check_fault)
    monkeypatch.setattr(Scene, "_build", build)
    w.scene.reset(4, rng=np.random.default_rng(0))
    assert calls["builds"] == 2  # dropped again after the fault
    assert w.scene.settle_fault is None and w.scene.settled
    assert w.scene.window_speeds(0.1).max() < w.cfg.scene.settle_speed
    assert w.scene.count_in_workspace() == 4


def test_out_margin_keeps_an_object_just_past_the_edge_in_play():
    """``scene.out_margin``: a cube whose centre lies 5 mm past the edge (still half in the
    heightmap) stays in play with a 1 cm margin and is out with none; 2 cm past is out."""
    for margin, x, inside in ((0.0, -0.729, False), (0.01, -0.729, True), (0.01, -0.744, False)):
        world = SimWorld(SimConfig(scene={"out_margin": margin}), seed=0)
        world.scene.place([ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025))])
        world.data.qpos[world.scene.objects[0].qpos_adr] = x  # x_min = -0.724
        world.scene.settle()
        assert (world.scene.count_in_workspace() == 1) is inside, (margin, x)
        assert (world.scene.objects_out() == []) is inside
    with pytest.raises(ValueError, match="out_margin"):
        SimConfig(scene={"out_margin": -0.01})


def test_border_share_drops_objects_at_the_edge_and_keeps_them_in_play():
    """``scene.reset(BorderDrop(...))``: after the drop settles, objects lie at the edge far
    more often than in the default drop, and every object is still over the workspace."""
    def near_edge(world):
        ws = world.workspace
        return sum(min(c[0] - ws.x_min, ws.x_max - c[0], c[1] - ws.y_min, ws.y_max - c[1]) < 0.04
                   for c in (T[:3, 3] for T in world.scene.object_poses().values()))

    from pushgrasp.hal.sim.samplers import BorderDrop

    counts = {}
    for share in (0.0, 0.5):
        world = SimWorld(SimConfig(), seed=21)
        n = 0
        for k in range(4):
            world.scene.reset(BorderDrop(10, border_share=share), rng=np.random.default_rng(k))
            assert world.scene.count_in_workspace() == 10 and world.scene.objects_out() == []
            n += near_edge(world)
        counts[share] = n
    # of 40 objects: 1 within 4 cm of the edge in the default drop; 20 dropped there with 0.5,
    # of which 11 stay (some roll in, some bounce out and are dropped again as any other); with
    # the drop's usual pull into the drop area they would end 6-9 cm in, as in the default
    assert counts[0.0] <= 3 and counts[0.5] >= 6, counts


def test_the_sim_scene_meets_the_contract_and_its_faults_reach_the_devices():
    """``world.scene`` is a ``hal.interfaces.Scene``; an object's fault (which the bare physics
    cannot see) is what ``world.raise_on_fault``, called by every device, raises."""
    from pushgrasp.hal.interfaces import Scene as SceneContract
    from pushgrasp.hal.sim.model import SimulationFault
    from pushgrasp.hal.sim.physics import SimPhysics

    world = SimWorld(SimConfig(), seed=0)
    assert isinstance(world.scene, SceneContract)
    world.scene.place([ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025))])
    world.data.qvel[world.scene.objects[0].dof_adr] = 50.0
    assert SimPhysics.check_fault(world) is None  # robot and contacts are fine
    assert world.check_fault() == world.scene.check_fault() == (
        "exploding velocity: object_0 at 50.0 m/s")
    with pytest.raises(SimulationFault, match="object_0 at 50.0 m/s"):
        world.raise_on_fault()

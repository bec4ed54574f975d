"""The apps build the workcell from config alone: robot=sim or robot=real, random or test case."""

import numpy as np
import pytest
from hydra import compose, initialize_config_module

from pushgrasp.apps.build import build_workcell, load_scenario, scenario_name
from pushgrasp.apps.config import (
    CONFIG_MODULE,
    ScenarioConfig,
    ScenarioKind,
    eval_config,
    register,
)
from pushgrasp.hal.real import RG2Gripper, UR5Arm
from pushgrasp.hal.sim import SimWorld

register()


@pytest.fixture(scope="module")
def cfgs():
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        yield {"sim": eval_config(compose("eval", overrides=["checkpoint=x"])),
               "real": eval_config(compose("eval", overrides=["checkpoint=x", "robot=real"]))}


def test_real_robot_is_a_config_change(cfgs):
    cell = build_workcell(cfgs["real"], load_scenario("random26"), seed=0)
    assert isinstance(cell.arm, UR5Arm) and isinstance(cell.gripper, RG2Gripper)
    assert cell.scene is None and cell.objects_left() is None and cell.n_objects == 26
    assert not cell.arm.is_connected  # nothing is contacted until the app connects
    with pytest.raises(ValueError, match="robot=sim"):
        build_workcell(cfgs["real"], load_scenario("challenging/00"), seed=0)
    with pytest.raises(ValueError, match="heldout objects .resting orientations., which needs"):
        build_workcell(cfgs["real"], load_scenario("heldout_novel"), seed=0)


def test_sim_test_case_workcell(cfgs):
    cell = build_workcell(cfgs["sim"], load_scenario("novel/00"), seed=0)
    assert cell.scene is not None and len(cell.testcase) == 8
    world = SimWorld(seed=1)
    other = build_workcell(cfgs["sim"], load_scenario("train"), seed=0, world=world)
    assert other.scene is world.scene and other.testcase is None and other.n_objects == 10


def test_training_on_mixed_shapes_drops_blocks_and_toys(cfgs):
    """``scenario=train scenario.shapes=mixed``: the 10 objects of a reset are blocks and
    training toys (no novel or held-out shape), the toy containers upright."""
    import dataclasses

    import numpy as np

    from pushgrasp.hal.sim.shapes import SHAPES, TOY_SHAPES, TRAINING_SHAPES

    sc = dataclasses.replace(load_scenario("train"), shapes="mixed")
    cell = build_workcell(cfgs["sim"], sc, seed=1)
    drawn = []
    for _ in range(3):
        cell.reset()
        live = cell.scene.live_objects()
        assert len(live) == 10
        drawn += [o.spec.shape for o in live]
        for o in live:
            if SHAPES[o.spec.shape].upright:
                assert o.spec.euler[:2] == (0.0, 0.0), o.spec
    assert set(drawn) <= set(TRAINING_SHAPES) | set(TOY_SHAPES)
    assert set(drawn) & set(TRAINING_SHAPES) and set(drawn) & set(TOY_SHAPES)
    assert 0.25 < np.mean([s in TOY_SHAPES for s in drawn]) < 0.75


def test_scenario_names():
    f = ScenarioConfig(name="file", kind=ScenarioKind.testcase, testcase="/x/my_case.txt")
    assert scenario_name(f) == "my_case"
    assert scenario_name(load_scenario("novel/02")) == "novel/02"


def test_heldout_novel_scenario_drops_held_out_shapes_upright(cfgs):
    """``scenario=heldout_novel``: 8 objects per reset, every one a held-out shape (in no test
    case, never trained on), resting upright (or leaning on a neighbour) after the drop; the
    paper's random scenarios still drop training blocks."""
    import numpy as np

    from pushgrasp.hal.sim.shapes import HELDOUT_SHAPES

    sc = load_scenario("heldout_novel")
    assert (sc.kind, sc.n_objects, sc.shapes, sc.orientation) == (
        ScenarioKind.random, 8, "heldout", "resting")
    cell = build_workcell(cfgs["sim"], sc, seed=0)
    cell.reset()
    live = cell.scene.live_objects()
    assert len(live) == 8 and {o.spec.shape for o in live} <= set(HELDOUT_SHAPES)
    assert len({o.spec.shape for o in live}) >= 3  # drawn, not one shape repeated
    tilt = np.degrees(np.arccos(np.clip([T[2, 2] for T in cell.scene.object_poses().values()],
                                        -1.0, 1.0)))
    assert tilt.max() < 45.0 and np.median(tilt) < 5.0  # upright, or leaning on a neighbour
    from pushgrasp.apps.config import SCENARIO_SHAPE_SETS
    from pushgrasp.hal.sim.shapes import SHAPE_SETS

    assert set(SCENARIO_SHAPE_SETS) == set(SHAPE_SETS)  # the config names every library set
    from pushgrasp.hal.sim.samplers import RandomDrop

    blocks = build_workcell(cfgs["sim"], load_scenario("random26"), seed=0)
    assert blocks.sampler == RandomDrop(26)  # VPG's drop of training blocks
    with pytest.raises(ValueError, match="scenario.shapes must be one of blocks|novel|heldout"):
        ScenarioConfig(name="x", shapes="tools")
    with pytest.raises(ValueError, match="scenario.orientation must be random|resting"):
        ScenarioConfig(name="x", orientation="upright")


def test_scenario_border_share_reaches_the_drop_and_bad_values_are_refused(cfgs):
    """``scenario=train scenario.border_share=0.3``: 3 of the 10 dropped blocks are the drop's
    border objects; the real robot, which cannot drop objects, refuses it by name."""
    import dataclasses

    sc = dataclasses.replace(load_scenario("train"), border_share=0.3, border_band=0.02)
    cell = build_workcell(cfgs["sim"], sc, seed=1)
    cell.reset()
    assert sum(o.spec.keep_xy for o in cell.scene.objects) == 3
    plain = build_workcell(cfgs["sim"], load_scenario("train"), seed=1)
    plain.reset()
    assert len(plain.scene.objects) == 10 and not any(o.spec.keep_xy for o in plain.scene.objects)
    with pytest.raises(ValueError, match="border_share=0.3, which drops objects in the sim"):
        build_workcell(cfgs["real"], sc, seed=0)
    with pytest.raises(ValueError, match=r"scenario.border_share must be in \[0, 1\]"):
        ScenarioConfig(name="x", border_share=2.0)
    with pytest.raises(ValueError, match=r"scenario.border_band must be in \(0, 0.1\] m"):
        ScenarioConfig(name="x", border_band=0.5)


def test_scenario_layout_packed_places_packed_clusters_and_bad_values_are_refused(cfgs):
    """``scenario=train scenario.layout=packed``: a reset places the 10 blocks in packed grids
    that stay in the workspace as they settle; the real robot and other shape sets refuse it."""
    import dataclasses

    import mujoco

    sc = dataclasses.replace(load_scenario("train"), layout="packed")
    cell = build_workcell(cfgs["sim"], sc, seed=2)
    cell.reset()
    scene = cell.scene
    assert len(scene.objects) == 10 and scene.count_in_workspace() == 10
    m, d = scene.world.model, scene.world.data
    geoms = {o.name: range(m.body_geomadr[o.body_id], m.body_geomadr[o.body_id]
                           + m.body_geomnum[o.body_id]) for o in scene.objects}
    fromto = np.zeros(6)

    def distance(a, b):
        return min(mujoco.mj_geomDistance(m, d, g, h, 0.05, fromto)
                   for g in geoms[a] for h in geoms[b])

    names = list(geoms)
    nearest = [min(distance(a, b) for b in names if b != a) for a in names]
    # most blocks settle within 5 mm of a neighbour (9 here; VPG's drop with this seed: 2, and
    # 0-7 over seeds 2-7)
    assert sum(x < 0.005 for x in nearest) >= 8
    with pytest.raises(ValueError, match="layout=packed, which places objects in the sim"):
        build_workcell(cfgs["real"], sc, seed=0)
    with pytest.raises(ValueError, match="scenario.layout must be drop|packed"):
        ScenarioConfig(name="x", layout="grid")
    with pytest.raises(ValueError, match="scenario.layout=packed packs blocks"):
        ScenarioConfig(name="x", layout="packed", shapes="mixed")
    from pushgrasp.hal.sim.samplers import PackedGrid

    assert cell.sampler == PackedGrid(10)

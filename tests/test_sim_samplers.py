"""Scene samplers: each refuses bad settings where it is built, draws reproducibly from the
generator it is handed, resizes, and a scene reset builds exactly what it drew."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pushgrasp.hal.interfaces import SceneSampler  # noqa: E402
from pushgrasp.hal.sim import SimConfig, SimWorld  # noqa: E402
from pushgrasp.hal.sim.objects import ObjectSpec  # noqa: E402
from pushgrasp.hal.sim.samplers import BorderDrop, PackedGrid, RandomDrop, TestCase  # noqa: E402
from pushgrasp.hal.sim.shapes import HELDOUT_SHAPES, TRAINING_SHAPES  # noqa: E402
from pushgrasp.workspace import Workspace  # noqa: E402

CUBE = ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.5, 0.0, 0.025))
SAMPLERS = [RandomDrop(5), BorderDrop(5, border_share=0.4), PackedGrid(5), TestCase((CUBE,))]


@pytest.mark.parametrize("sampler", SAMPLERS, ids=lambda s: type(s).__name__)
def test_every_sampler_is_a_scene_sampler_and_draws_reproducibly(sampler):
    assert isinstance(sampler, SceneSampler)
    ws = Workspace()
    a = sampler.draw(np.random.default_rng(7), ws)
    assert a == sampler.draw(np.random.default_rng(7), ws)
    assert len(a) == sampler.n_objects and all(isinstance(o, ObjectSpec) for o in a)


def test_bad_settings_are_refused_where_the_sampler_is_built():
    for bad, match in [(lambda: RandomDrop(-1), "n_objects must be a whole number >= 0"),
                       (lambda: RandomDrop(2.5), "n_objects must be a whole number >= 0"),
                       (lambda: RandomDrop(3, shapes=()), "at least one shape"),
                       (lambda: RandomDrop(3, shapes=("cube", "ball")),
                        "unknown object shape 'ball'"),
                       (lambda: BorderDrop(3, border_share=1.5), r"border_share must be in \[0"),
                       (lambda: BorderDrop(3, border_share=0.5, border_band=0.2),
                        r"border_band must be in \(0, 0.1\] m"),
                       (lambda: PackedGrid(3, gap=0.05), r"packed gap must be in \[0, 0.02\] m"),
                       (lambda: PackedGrid(3, shapes=HELDOUT_SHAPES[:1] + ("ball",)),
                        "unknown object shape 'ball'")]:
        with pytest.raises(ValueError, match=match):
            bad()
    with pytest.raises(TypeError, match="test case object 1 must be an ObjectSpec, got str"):
        TestCase((CUBE, "cube"))
    with pytest.raises(TypeError, match="border_share"):
        BorderDrop(3)  # the share is what makes it a border drop: no default


def test_resized_and_placing():
    """A random sampler resizes to a new count keeping every other setting; a test case keeps
    its objects; any sampler's ``placing`` is a test case of the given objects."""
    drop = BorderDrop(26, shapes=TRAINING_SHAPES[:2], resting=True, border_share=0.3)
    assert drop.resized(10) == BorderDrop(10, shapes=TRAINING_SHAPES[:2], resting=True,
                                          border_share=0.3)
    with pytest.raises(ValueError, match="n_objects"):
        drop.resized(-2)
    case = TestCase((CUBE,), name="challenging/00")
    assert case.resized(10) is case and case.objects == (CUBE,) and drop.objects is None
    moved = ObjectSpec("cube", (1.0, 0.0, 0.0), (-0.4, 0.0, 0.025))
    assert case.placing([moved]) == TestCase((moved,)) == PackedGrid(4).placing([moved])
    assert (drop.dropped, drop.checked, case.dropped, case.checked, PackedGrid(2).dropped) == (
        True, False, False, True, False)


def test_a_border_drop_of_no_share_draws_vpgs_drop_and_the_last_share_at_the_border():
    ws = Workspace()
    plain = RandomDrop(10).draw(np.random.default_rng(3), ws)
    assert BorderDrop(10, border_share=0.0).draw(np.random.default_rng(3), ws) == plain
    border = BorderDrop(10, border_share=0.3).draw(np.random.default_rng(3), ws)
    assert [o.keep_xy for o in border] == [False] * 7 + [True] * 3


def test_a_scene_reset_builds_what_the_sampler_drew_and_recovers_the_same_way():
    """Placed samplers start where they drew their objects (a packed grid from the same
    generator state, a test case as given); a number is a drop of training blocks."""
    world = SimWorld(SimConfig(), seed=0)
    grid = PackedGrid(4)
    drawn = grid.draw(np.random.default_rng(11), world.workspace)
    world.scene.reset(grid, rng=np.random.default_rng(11))
    assert [o.spec for o in world.scene.objects] == drawn
    world.scene.reset(TestCase((CUBE,)))
    assert [o.spec for o in world.scene.objects] == [CUBE]
    world.data.qvel[world.scene.objects[0].dof_adr] = np.nan
    assert "non-finite" in world.scene.recover()
    assert [o.spec for o in world.scene.objects] == [CUBE] and world.scene.check_fault() is None
    world.scene.reset(3)
    assert len(world.scene.objects) == 3
    assert {o.spec.shape for o in world.scene.objects} <= set(TRAINING_SHAPES)

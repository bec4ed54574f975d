"""Selection rules: the factory's list, the protocol every rule meets, each rule's mask on its
own (the agent-level behaviour of each rule is in test_learning_agent.py)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch

from pushgrasp.learning.config import AgentConfig
from pushgrasp.learning.selection import Candidates, SelectionRule, selection_rules
from pushgrasp.learning.selection.argmax import greedy
from pushgrasp.learning.selection.edge_first import EdgeFirst
from pushgrasp.learning.selection.landing import LandingCheck
from pushgrasp.learning.selection.no_repeat import NoRepeat
from pushgrasp.learning.selection.object_mask import ObjectMask
from pushgrasp.workcell import Action

SIZE = 32


def test_the_factory_composes_the_rules_the_config_switches_on_masks_first():
    assert selection_rules(AgentConfig(), 36) == []  # the paper: eq. 40 alone
    cell = SimpleNamespace(landing_check=lambda height, k: None)
    every = selection_rules(AgentConfig(action_mask="objects", no_change_skip_pixels=2,
                                        edge_first_pixels=10), 16, cell)
    assert [type(r) for r in every] == [ObjectMask, LandingCheck, NoRepeat, EdgeFirst]
    assert all(isinstance(r, SelectionRule) for r in every)
    assert [r.selection_only for r in every] == [False, False, True, True]
    landing, no_repeat = every[1], every[2]
    assert landing.source is cell.landing_check and landing.num_rotations == 16
    assert no_repeat.num_rotations == 16
    # a workcell without a landing check (the real robot's test doubles, a bare agent): none
    assert selection_rules(AgentConfig(), 36, SimpleNamespace()) == []


def test_the_factory_refuses_a_bad_setting_by_name():
    import pytest

    with pytest.raises(ValueError, match="agent.edge_first_pixels"):
        selection_rules(AgentConfig(edge_first_pixels=-1), 36)


def test_no_repeat_skips_one_rotation_step_of_the_networks_count_and_the_jaw_line():
    """With 16 rotations (22.5 degrees a step) a failed grasp at r = 0 skips r = 15, 0, 1 and
    the same jaw 180 degrees apart, r = 7, 8, 9; a push skips its own direction only."""
    rule = NoRepeat(2, 16)
    assert rule.skipped_rotations("grasp", 0) == [0, 1, 7, 8, 9, 15]
    assert rule.skipped_rotations("push", 0) == [0, 1, 15]
    assert NoRepeat(2, 36).skipped_rotations("grasp", 0) == [0, 1, 17, 18, 19, 35]
    g = torch.zeros(16, SIZE, SIZE)
    c = Candidates({"grasp": g}, np.zeros((SIZE, SIZE), np.float32))
    assert rule.restrict(c) is c  # nothing remembered
    rule.observe(Action("grasp", 0, 10, 10, 0.0, num_rotations=16), False, changed=False)
    masks = rule.restrict(c).masks["grasp"]
    assert masks.shape == (16, SIZE, SIZE)
    blocked = {int(r) for r in torch.nonzero(~masks[:, 10, 10]).flatten()}
    assert blocked == {0, 1, 7, 8, 9, 15}
    assert bool(masks[0, 10, 13]) and not bool(masks[0, 12, 12])  # 3 px away vs 2 px away
    rule.reset()
    assert rule.restrict(c) is c


def test_object_mask_and_landing_check_narrow_candidates_without_touching_the_maps():
    height = np.zeros((SIZE, SIZE), np.float32)
    height[10, 10] = 0.05
    g = torch.zeros(36, SIZE, SIZE)
    g[2, 25, 25], g[3, 10, 12] = 2.0, 1.0  # the table far off, then beside the object
    c = Candidates({"grasp": g}, height)
    masked = ObjectMask(0.01, 5, 25).restrict(c)
    assert masked.maps is c.maps and c.masks is None
    assert (greedy(c.maps).row, greedy(masked.maps, masked.masks).row) == (25, 10)
    asked = []
    landing = LandingCheck(lambda h, k: (lambda r, i, j: asked.append(k) or j != 12), 36)
    both = landing.restrict(masked)
    assert greedy(both.maps, both.masks, both.accept).col != 12 and set(asked) == {36}

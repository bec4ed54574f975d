"""The selection rules of an agent's config, as one list in the order they apply.

``selection_rules(cfg, num_rotations, workcell)`` is the one place the rules are composed: the
trainer (and so the Ape-X learner, a trainer over its actors' landing check), the Ape-X actors
and the evaluation each build their agent's rules here. The paper's selection (eq. 40 alone) is
the empty list.
"""

from __future__ import annotations

from pushgrasp.learning.config import AgentConfig
from pushgrasp.learning.selection.edge_first import EdgeFirst
from pushgrasp.learning.selection.landing import LandingCheck, LandingSource
from pushgrasp.learning.selection.no_repeat import NoRepeat
from pushgrasp.learning.selection.object_mask import ObjectMask
from pushgrasp.learning.selection.rule import SelectionRule


def selection_rules(cfg: AgentConfig, num_rotations: int,
                    workcell: object | None = None) -> list[SelectionRule]:
    """The rules ``cfg`` switches on, for networks of ``num_rotations`` rotations:
    ``action_mask: objects`` (:class:`ObjectMask`), the ``landing_check`` of ``workcell`` when
    it has one (:class:`LandingCheck`; ``primitives.grasp_landing``), ``no_change_skip_pixels``
    > 0 (:class:`NoRepeat`) and ``edge_first_pixels`` > 0 (:class:`EdgeFirst`), in that order:
    the masks first, the override of the greedy action last."""
    cfg.validate()
    landing: LandingSource | None = getattr(workcell, "landing_check", None)
    rules: list[SelectionRule] = []
    if cfg.action_mask == "objects":
        rules.append(ObjectMask(cfg.mask_height, cfg.grasp_mask_pixels, cfg.push_mask_pixels))
    if landing is not None:
        rules.append(LandingCheck(landing, num_rotations))
    if cfg.no_change_skip_pixels > 0:
        rules.append(NoRepeat(cfg.no_change_skip_pixels, num_rotations))
    if cfg.edge_first_pixels > 0:
        rules.append(EdgeFirst(cfg.edge_first_pixels, cfg.edge_first_bonus, cfg.mask_height))
    return rules

"""The protocol of a selection rule: its mask or override, what it observes, its reset.

A rule narrows the :class:`~pushgrasp.learning.selection.candidates.Candidates` of a heightmap
(``restrict``) and may replace the greedy action (``override``). ``selection_only`` rules apply
to the greedy choice alone; the others also bound exploration's argmax and eq. 34's
``max_a Q_target(s', a)`` (the labels range over the actions selection may take). A rule with
memory learns from each executed action (``observe``) and forgets it for a new scene
(``reset``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from pushgrasp.learning.selection.candidates import Candidates
from pushgrasp.workcell import Action


@runtime_checkable
class SelectionRule(Protocol):
    """One rule of selection (see the module docstring)."""

    selection_only: bool

    def restrict(self, c: Candidates) -> Candidates:
        """``c`` narrowed by this rule (``c`` itself when it changes nothing)."""
        ...

    def override(self, best: Action, c: Candidates) -> Action:
        """The action to take instead of the greedy ``best`` on ``c`` (``best`` itself: none)."""
        ...

    def observe(self, action: Action, grasp_success: bool, changed: bool | None) -> None:
        """How the selected ``action`` went (``changed``: eq. 45's change; None: not known)."""
        ...

    def reset(self) -> None:
        """A new scene: forget what was observed in the last."""
        ...


class Stateless:
    """The parts of :class:`SelectionRule` a rule without an override or memory leaves as is."""

    def override(self, best: Action, c: Candidates) -> Action:
        return best

    def observe(self, action: Action, grasp_success: bool, changed: bool | None) -> None:
        pass

    def reset(self) -> None:
        pass

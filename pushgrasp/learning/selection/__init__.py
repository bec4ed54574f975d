"""Action selection as small parts: the paper's argmax (eqs 38-40) and the rules around it.

- ``argmax``       eq. 40: the best pixel, rotation and primitive over the allowed actions
- ``candidates``   what the rules narrow: the Q maps, the allowed pixels, a grasp check
- ``rule``         the :class:`SelectionRule` protocol every rule implements
- ``object_mask``  ``agent.action_mask: objects``: act only near an object (SPOT)
- ``landing``      ``primitives.grasp_landing``: grasp only where the fingers can land
- ``no_repeat``    ``agent.no_change_skip_pixels``: do not repeat an action that changed nothing
- ``edge_first``   ``agent.edge_first_pixels``: clear objects at the workspace's border first
- ``factory``      :func:`selection_rules`: the list of rules of an agent's config
"""

from pushgrasp.learning.selection.candidates import Candidates
from pushgrasp.learning.selection.factory import selection_rules
from pushgrasp.learning.selection.rule import SelectionRule

__all__ = ["Candidates", "SelectionRule", "selection_rules"]

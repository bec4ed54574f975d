"""loss_phases.py EVAL-OVERRIDES...: ``pushgrasp-eval`` with every object loss described.

Runs the evaluation as given (``python docs/results/scripts/loss_phases.py checkpoint=... seed=1000
...``) and, each time an action leaves an object outside the workspace that was inside before it,
prints one ``LOSS`` line: the action, the lost object and its shape, where it was and where it
ended, and how far it moved in each phase of the action (approach, descend, close, lift, home for a
grasp; approach, descend, stroke, rise, home for a push), from snapshots of every object's position
taken after each arm motion and each gripper close. A measurement aid for
docs/experiments/lost_objects.md; it changes nothing the evaluation does: it listens to the
workcell's actions (``Workcell.action_listeners``) and the simulated devices' commands
(``motion_listeners``).
"""
import sys

import numpy as np

from pushgrasp.apps import build

PHASES = {"grasp": ["approach", "descend", "lift", "home"],
          "push": ["approach", "descend", "stroke", "rise", "home"]}


def describe_losses(cell) -> None:
    """Listen to ``cell`` and print a LOSS line for every object an action loses."""
    scene = cell.scene
    action_state: dict = {}  # the action running: its phases, labels and objects out before

    def on_motion(event) -> None:
        if not action_state:
            return
        phases = action_state["phases"]
        if event.device == "arm" and event.command == "execute" and event.error is None:
            label = next(action_state["names"], "move")
            if label == "lift" and all(p != "close" for p, _ in phases):
                label = "home"  # a blocked descent goes home without closing or lifting
            phases.append((label, scene.object_centres()))
        elif event.device == "gripper" and event.command == "close":
            phases.append(("close", scene.object_centres()))

    def on_action(action, outcome) -> None:
        if outcome is None:
            action_state.update(phases=[("start", scene.object_centres())],
                                names=iter(PHASES[action.primitive]),
                                out_before=set(scene.objects_out()))
            return
        phases, out_before = action_state["phases"], action_state["out_before"]
        action_state.clear()
        centres = scene.object_centres()
        for name in sorted(set(scene.objects_out()) - out_before):
            obj = next(o for o in scene.objects if o.name == name)
            end = centres[name]
            moves, prev = [], phases[0][1][name]
            for phase, snap in phases[1:]:
                if name in snap:
                    moves.append(f"{phase}:{np.linalg.norm(snap[name][:2] - prev[:2]) * 100:.1f}cm")
                    prev = snap[name]
            moves.append(f"after:{np.linalg.norm(end[:2] - prev[:2]) * 100:.1f}cm")
            print(f"LOSS {action.primitive} ok={outcome.grasp_success} at "
                  f"{np.round(outcome.position, 3)} th={outcome.theta:.2f} obj {name} "
                  f"{getattr(obj.spec, 'shape', '?')} from {np.round(phases[0][1][name], 3)} to "
                  f"{np.round(end, 3)} | {' '.join(moves)}", flush=True)

    cell.action_listeners.append(on_action)
    scene.world.motion_listeners.append(on_motion)


build.WORKCELL_HOOKS.append(describe_losses)

if __name__ == "__main__":
    from pushgrasp.apps.eval import main

    sys.argv = ["pushgrasp-eval"] + sys.argv[1:]
    main()

"""loss_phases.py EVAL-OVERRIDES...: ``pushgrasp-eval`` with every object loss described.

Runs the evaluation as given (``python docs/results/scripts/loss_phases.py checkpoint=... seed=1000
...``) and, each time an action leaves an object outside the workspace that was inside before it,
prints one ``LOSS`` line: the action, the lost object and its shape, where it was and where it
ended, and how far it moved in each phase of the action (approach, descend, close, lift, home for a
grasp; approach, descend, stroke, rise, home for a push), from snapshots of every object's position
taken after each arm motion and each gripper close. A measurement aid for docs/experiments/README.md
section 23; it changes nothing the evaluation does.
"""
import sys

import numpy as np

from pushgrasp import workcell

_execute = workcell.Workcell.execute
PHASES = {"grasp": ["approach", "descend", "lift", "home"],
          "push": ["approach", "descend", "stroke", "rise", "home"]}


def execute(self, action, heightmaps):
    scene, world = self.scene, self.scene._world

    def snapshot():
        return {o.name: world.data.qpos[o.qpos_adr:o.qpos_adr + 3].copy()
                for o in scene.live_objects()}

    phases = [("start", snapshot())]
    arm, gripper = self.arm, self.gripper
    arm_execute, gripper_close = arm.execute, gripper.close
    names = iter(PHASES[action.primitive])

    def move(*a, **k):
        r = arm_execute(*a, **k)
        label = next(names, "move")
        if label == "lift" and all(p != "close" for p, _ in phases):
            label = "home"  # a blocked descent goes home without closing or lifting
        phases.append((label, snapshot()))
        return r

    def close(*a, **k):
        try:
            return gripper_close(*a, **k)
        finally:
            phases.append(("close", snapshot()))

    arm.execute, gripper.close = move, close
    out_before = set(scene.objects_out())
    try:
        outcome = _execute(self, action, heightmaps)
    finally:
        arm.execute, gripper.close = arm_execute, gripper_close
    for name in sorted(set(scene.objects_out()) - out_before):
        obj = next(o for o in scene.objects if o.name == name)
        end = world.data.qpos[obj.qpos_adr:obj.qpos_adr + 3].copy()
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
    return outcome


workcell.Workcell.execute = execute

if __name__ == "__main__":
    from pushgrasp.apps.eval import main

    sys.argv = ["pushgrasp-eval"] + sys.argv[1:]
    main()

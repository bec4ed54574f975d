"""Faults injected on the twin in the middle of an episode of the evaluation loop
(``apps.eval.run_episode`` over a ``Workcell`` of a ``TwinCell``, a one-cube test case, a
scripted policy) and of the training loop (``learning.trainer.Trainer``, a tiny model): the
action is recorded as faulted with its reason, the arm is left at rest inside the safe box, every
executed action has exactly one row, no replay transition is doubled, and the loop goes on.

The oracle of "at rest inside the safe box" is MuJoCo's arm state checked with the adapters'
own safety box; of "one row per action", the actions the workcell reported to its listeners.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from pushgrasp.apps.eval import Decision, run_episode
from pushgrasp.control.config import PrimitiveConfig
from pushgrasp.hal.interfaces import HardwareTimeout
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.config import CameraConfig, RealConfig
from pushgrasp.hal.sim.objects import ObjectSpec
from pushgrasp.hal.sim.samplers import TestCase
from pushgrasp.hal.twin.cell import TwinCell
from pushgrasp.hal.twin.config import TwinConfig
from pushgrasp.workcell import Action, Workcell

pytestmark = pytest.mark.usefixtures("no_leaked_threads")

CUBE_XY = (-0.5, 0.0)
CUBE = [ObjectSpec("cube", (0.9, 0.3, 0.2), (*CUBE_XY, 0.026))]


class Episode:
    """A twin, its workcell over the one-cube case, and the actions the workcell executed."""

    def __init__(self, **twin) -> None:
        real = RealConfig(host="127.0.0.1", camera=CameraConfig(pose_file="", warmup_frames=1,
                                                                timeout_ms=1000))
        self.cell = TwinCell(TwinConfig(time_scale=4.0, confirm_unlock=True, real=real, **twin),
                             seed=0)
        self.wc = Workcell.from_world(self.cell, PrimitiveConfig(), sampler=TestCase(CUBE),
                                      n_objects=1)
        self.executed: list[Action] = []
        self.before_action: list = []  # callables run as the next action starts
        self.after_action: list = []  # callables run as the next action has ended
        self.wc.action_listeners.append(self._listen)
        self.wc.connect()

    def _listen(self, action, outcome) -> None:
        if outcome is None:
            while self.before_action:
                self.before_action.pop(0)()
        else:
            self.executed.append(action)
            while self.after_action:
                self.after_action.pop(0)()

    def policy(self, primitive: str, xy=CUBE_XY):
        row, col = self.wc.view.xy_to_pixel(*xy)
        return lambda hm: Decision(Action(primitive, 0, row, col, 1.0), None, None)

    def run(self, primitive: str = "grasp", xy=CUBE_XY, max_actions: int = 2) -> list[dict]:
        self.wc.reset()
        rows, _ = run_episode(self.wc, self.policy(primitive, xy), lambda a, b, e: True, 1, 10,
                              max_actions)
        return rows

    def close(self) -> None:
        self.wc.disconnect()
        self.cell.close()


@pytest.fixture
def episode():
    made = []

    def make(**twin) -> Episode:
        made.append(Episode(**twin))
        return made[-1]

    yield make
    for e in made:
        e.close()


def assert_stopped_in_the_safe_box(cell: TwinCell) -> None:
    deadline = time.monotonic() + 2.0

    def speed() -> float:
        with cell.lock:  # the world is the controller thread's: read it under its lock
            return float(np.abs(cell.world.data.qvel[:6]).max())

    while speed() > 0.01:
        assert time.monotonic() < deadline, "the arm is still moving"
        time.sleep(0.01)
    with cell.controller.lock:
        q = cell.world.data.qpos[:6].copy()
    guard = cell.arm.connection.guard
    guard.check_joints(q, "the arm after the fault")
    guard.check_points(guard.tool_points_in_base(q), "the arm after the fault")
    assert cell.controller.runtime_state == rtde.RUNTIME_STOPPED
    assert cell.controller.safety_mode == 1 and guard.stopped is None


def assert_one_row_per_action(rows: list[dict], executed: list[Action]) -> None:
    assert [r["step"] for r in rows] == list(range(len(rows)))
    assert [(r["primitive"], r["row"], r["col"]) for r in rows] == \
        [(a.primitive, a.row, a.col) for a in executed]


def assert_the_next_run_goes_on(e: Episode) -> None:
    e.executed.clear()
    rows = e.run("grasp")
    assert_one_row_per_action(rows, e.executed)
    assert rows[0]["fault"] is None and rows[0]["grasp_success"]
    assert rows[-1]["reset"] == "empty workspace"


def test_rtde_connection_dropped_during_a_grasp(episode):
    e = episode()
    e.before_action.append(lambda: e.cell.controller.fault_during_motion("drop", after=0.3))
    rows = e.run("grasp")
    assert_one_row_per_action(rows, e.executed)
    assert len(rows) == 1 and rows[0]["reset"] == "fault"
    fault = rows[0]["fault"]
    assert fault.startswith("ConnectionLost") and "closed the connection" in fault
    assert e.cell.arm.connection.healthy  # reconnected by the recovery
    assert_stopped_in_the_safe_box(e.cell)
    assert_the_next_run_goes_on(e)


def test_protective_stop_during_a_push_is_unlocked_after_5_controller_seconds(episode):
    e = episode(force_limit=5.0)  # pushing the cube takes ~13 N
    rows = e.run("push", (CUBE_XY[0] - 0.06, CUBE_XY[1]))
    assert_one_row_per_action(rows, e.executed)
    assert len(rows) == 1 and rows[0]["reset"] == "fault"
    assert rows[0]["fault"].startswith("ProtectiveStop")
    c = e.cell.controller
    kinds = [k for _, k, _ in c.events]
    assert "force_limit" in [v for _, k, v in c.events if k == "fault"]
    (since,) = [v for _, k, v in c.events if k == "unlock"]
    assert since >= 5.0  # UR's rule, counted in controller seconds
    assert since < 5.0 + 4 * 1.0  # and not much later (time_scale 4: 1 s wall is 4 s)
    assert "unlock" in kinds
    assert any(line.lower() == "unlock protective stop" for line in c.dashboard_log)
    assert_stopped_in_the_safe_box(e.cell)
    c.force_limit = 150.0
    assert_the_next_run_goes_on(e)


def test_a_refused_program_faults_the_action(episode):
    e = episode()
    e.before_action.append(lambda: e.cell.controller.refuse_programs(1, "test refusal"))
    rows = e.run("grasp")
    assert_one_row_per_action(rows, e.executed)
    assert len(rows) == 1 and rows[0]["reset"] == "fault"
    assert rows[0]["fault"].startswith("HardwareTimeout")
    assert "program refused: test refusal" in e.cell.controller.errors
    assert_stopped_in_the_safe_box(e.cell)
    assert_the_next_run_goes_on(e)


def test_controller_restarted_between_two_runs(episode):
    e = episode()
    rows = e.run("grasp", max_actions=1)
    assert_one_row_per_action(rows, e.executed)
    e.cell.controller.restart()  # powered off, every connection gone
    assert e.cell.controller.robot_mode == rtde.ROBOT_MODE_POWER_OFF
    assert_the_next_run_goes_on(e)  # the table reset brings the robot back first
    log = [line.lower() for line in e.cell.controller.dashboard_log]
    assert "power on" in log and "brake release" in log
    assert_stopped_in_the_safe_box(e.cell)


def count_camera_connects(e: Episode) -> list[int]:
    """A one-item list counting the camera adapter's ``connect()`` calls from now on."""
    calls, connect = [0], e.cell.camera.connect

    def counted() -> None:
        calls[0] += 1
        connect()

    e.cell.camera.connect = counted
    return calls


def test_camera_frames_stopping_2s_is_a_hardware_timeout_in_the_adapter(episode):
    e = episode()
    e.wc.reset()
    e.cell.twin_camera.stop_frames(2.0)  # controller seconds; the adapter waits 1 s
    with pytest.raises(HardwareTimeout, match="no frame"):
        e.cell.camera.read()


def test_camera_frames_stopping_2s_after_an_action_fault_it_and_the_next_run_goes_on(episode):
    e = episode()
    connects = count_camera_connects(e)
    e.after_action.append(lambda: e.cell.twin_camera.stop_frames(2.0))  # the adapter waits 1 s
    rows = e.run("grasp")
    assert_one_row_per_action(rows, e.executed)
    assert len(rows) == 1 and rows[0]["reset"] == "fault"
    fault = rows[0]["fault"]
    assert fault.startswith("HardwareTimeout") and "no frame within" in fault
    assert connects[0] >= 1  # the camera was restarted
    assert_stopped_in_the_safe_box(e.cell)
    assert_the_next_run_goes_on(e)


def test_camera_frames_stopping_2s_right_after_a_reset_restart_the_camera_and_fault_nothing(
        episode):
    e = episode()
    connects = count_camera_connects(e)
    e.wc.reset()
    e.cell.twin_camera.stop_frames(2.0)
    hm = e.wc.observe()  # no action to fault: the camera is restarted, the run can start
    assert connects[0] >= 1 and np.asarray(hm.height).shape == e.wc.view.shape
    assert e.wc.needs_reset() is None
    assert_the_next_run_goes_on(e)


# -- the training loop ---------------------------------------------------------------------------

def inject_camera_stop(e: Episode, trainer) -> None:  # noqa: ARG001
    e.after_action.append(lambda: e.cell.twin_camera.stop_frames(2.0))


def inject_rtde_drop(e: Episode, trainer) -> None:  # noqa: ARG001
    e.before_action.append(lambda: e.cell.controller.fault_during_motion("drop", after=0.3))


def inject_refused_program(e: Episode, trainer) -> None:  # noqa: ARG001
    e.before_action.append(lambda: e.cell.controller.refuse_programs(1, "test refusal"))


def inject_protective_stop_in_a_push(e: Episode, trainer) -> None:
    """The trainer's next selection becomes a push into the cube's side, under a 5 N force
    limit (pushing the cube takes ~13 N): a protective stop raised by the contact, mid-push."""
    agent, select = trainer.agent, trainer.agent.select
    row, col = e.wc.view.xy_to_pixel(CUBE_XY[0] - 0.06, CUBE_XY[1])

    def push_once(*args, **kwargs):
        agent.select = select
        sel = select(*args, **kwargs)
        sel.action = Action("push", 0, row, col, float(sel.action.q_value),
                            sel.action.num_rotations)
        return sel

    agent.select = push_once
    e.cell.controller.force_limit = 5.0
    e.after_action.append(lambda: setattr(e.cell.controller, "force_limit", 150.0))


@pytest.mark.parametrize("inject, reason, stored", [
    (inject_camera_stop, "HardwareTimeout: RealSense: no frame within", False),
    (inject_rtde_drop, "ConnectionLost", True),
    (inject_refused_program, "HardwareTimeout", True),
    (inject_protective_stop_in_a_push, "ProtectiveStop", True),
])
def test_a_fault_in_training_logs_one_row_per_iteration_and_no_doubled_transition(
        episode, tmp_path, inject, reason, stored):
    from pushgrasp.learning.config import (
        AgentConfig,
        LearningConfig,
        ModelConfig,
        ReplayConfig,
        TrainerConfig,
    )
    from pushgrasp.learning.replay import PRIMITIVE_NAMES
    from pushgrasp.learning.trainer import Trainer

    e = episode()
    model = ModelConfig(name="tiny", trunk="light", trunk_scale=0.5, trunk_stride=4,
                        light_channels=[8, 8], head_channels=8, device="cpu", precision="fp32")
    cfg = LearningConfig(model=model, agent=AgentConfig(target_sync_every=4),
                         replay=ReplayConfig(capacity=16, batch_size=1),
                         trainer=TrainerConfig(iterations=3, run_dir=str(tmp_path), seed=0,
                                               n_objects=1))
    trainer = Trainer(cfg, e.wc)
    rows = [trainer.step()]
    unlocks = len([k for _, k, _ in e.cell.controller.events if k == "unlock"])
    inject(e, trainer)  # the second action faults
    rows += [trainer.step(), trainer.step()]
    trainer.close()
    if inject is inject_protective_stop_in_a_push:
        assert rows[1]["primitive"] == "push"
        assert "force_limit" in [v for _, k, v in e.cell.controller.events if k == "fault"]
        # unlocked once, over the dashboard, no sooner than UR's 5 s (controller seconds)
        (since,) = [v for _, k, v in e.cell.controller.events if k == "unlock"][unlocks:]
        assert since >= 5.0
    assert [r["iteration"] for r in rows] == [0, 1, 2]
    assert [r["iteration"] for r in trainer.log.rows()] == [0, 1, 2]  # one log row each
    assert [(r["primitive"], r["row"], r["col"]) for r in rows] == \
        [(a.primitive, a.row, a.col) for a in e.executed]
    faulted = rows[1]
    assert faulted["fault"].startswith(reason) and faulted["reset_reason"] == "fault"
    assert rows[0]["fault"] is None and rows[2]["fault"] is None  # training went on
    assert rows[2]["loss"] is not None
    assert (faulted["loss"] is not None) == stored
    # each stored transition once: the one whose next state was not observed is not stored
    assert len(trainer.replay) == (3 if stored else 2)
    kept = trainer.replay.get(np.arange(len(trainer.replay)))
    replayed = zip(kept.primitive, kept.row, kept.col, strict=True)
    assert [(PRIMITIVE_NAMES[int(p)], int(r), int(c)) for p, r, c in replayed] == \
        [(r["primitive"], r["row"], r["col"]) for r in rows if r["loss"] is not None]
    assert_stopped_in_the_safe_box(e.cell)

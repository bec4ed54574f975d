"""The fake UR controller itself: URScript execution with the package's kinematics, RG2, CLI."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from pushgrasp.hal.real import rtde
from pushgrasp.hal.real import urscript as us
from pushgrasp.hal.real.fake_controller import FakeRG2, FakeURController, parse_program
from pushgrasp.kinematics import dh

pytestmark = pytest.mark.usefixtures("no_leaked_threads")


class Client:
    """RTDE state + URScript channel to a fake, for driving it by hand."""

    def __init__(self, fake: FakeURController) -> None:
        self.fake = fake
        self.rtde = rtde.RTDEClient("127.0.0.1", fake.rtde_port)
        self.rtde.connect()
        self.rtde.setup_outputs(list(rtde.DEFAULT_OUTPUTS) + ["output_int_register_23",
                                                              "output_double_register_5"], 500)
        self.rtde.start()
        self.script = us.ScriptChannel("127.0.0.1", fake.script_port)
        self.script.connect()
        self.token = 0

    def run(self, lines, timeout: float = 5.0) -> rtde.State:
        """Send a program ending with a token and wait for the token."""
        self.token += 1
        token = self.token
        self.script.send(us.program(list(lines) + [f"write_output_integer_register(23, {token})"]))
        deadline = time.monotonic() + timeout
        s = self.rtde.wait_for_state(0)
        while s["output_int_register_23"] != token:
            assert time.monotonic() < deadline, f"program did not finish: {self.fake.errors}"
            s = self.rtde.wait_for_state(s.seq)
        return s

    def close(self) -> None:
        self.script.disconnect()
        self.rtde.disconnect()


@pytest.fixture
def client():
    with FakeURController() as fake:
        c = Client(fake)
        yield c
        c.close()


def test_binds_loopback_with_os_chosen_ports():
    with FakeURController() as a, FakeURController() as b:
        assert a.rtde_port != b.rtde_port and a.rtde_port not in (30004, 0)
        assert a._rtde_server.getsockname()[0] == "127.0.0.1"
        assert a._script_server.getsockname()[0] == "127.0.0.1"


def test_stream_rate_and_timestamps(client):
    s0 = client.rtde.wait_for_state(0)
    time.sleep(0.3)
    s1 = client.rtde.latest()
    n = s1.seq - s0.seq
    assert s1.timestamp - s0.timestamp == pytest.approx(n * 0.002, abs=1e-9)  # one tick each
    assert n > 60  # at least a fifth of 500 Hz even on a loaded machine


def test_movej_reaches_the_target_with_a_trapezoidal_profile(client):
    q0 = client.fake.q.copy()
    q1 = q0 + np.array([0.5, -0.2, 0.3, 0.1, 0.0, -0.4])
    t0 = client.fake.timestamp
    s = client.run([us.movej(q1, a=2.0, v=1.0)])
    np.testing.assert_allclose(s["actual_q"], q1, atol=1e-9)
    np.testing.assert_allclose(s["actual_TCP_pose"], us.pose_to_vector(dh.fk(q1)), atol=1e-9)
    # duration of a trapezoid over the largest move: D/v + v/a = 0.5 + 0.5
    moves = [(t, q) for t, q in client.fake.trace_since(t0)
             if np.abs(q - q1).max() > 1e-9 and np.abs(q - q0).max() > 1e-9]
    assert moves[-1][0] - moves[0][0] == pytest.approx(1.0, abs=0.01)
    speeds = np.abs(np.diff([q[0] for _, q in moves])) / 0.002
    assert speeds.max() == pytest.approx(1.0, abs=0.01)


def test_movej_with_time_and_pose_target(client):
    T = dh.fk(client.fake.q)
    T[:3, 3] += [0.05, -0.03, 0.02]
    t0 = client.fake.timestamp
    s = client.run([us.movej(T, t=0.6)])
    np.testing.assert_allclose(dh.fk(np.asarray(s["actual_q"])), T, atol=2e-6)  # 6 decimals
    moving = [t for t, q in client.fake.trace_since(t0)]
    assert moving  # and the timing was honoured:
    q_end = np.asarray(s["actual_q"])
    end = max(t for t, q in client.fake.trace_since() if np.abs(q - q_end).max() > 1e-9)
    assert end - t0 == pytest.approx(0.6, abs=0.05)


def test_movel_moves_the_flange_along_a_straight_line(client):
    T0 = dh.fk(client.fake.q)
    T1 = T0.copy()
    T1[:3, 3] += [0.10, 0.05, -0.08]
    t0 = client.fake.timestamp
    s = client.run([us.movel(T1, a=1.0, v=0.2)])
    np.testing.assert_allclose(dh.fk(np.asarray(s["actual_q"])), T1, atol=1e-6)
    pts = np.array([dh.fk(q)[:3, 3] for t, q in client.fake.trace_since(t0)])
    d = T1[:3, 3] - T0[:3, 3]
    d /= np.linalg.norm(d)
    off_line = np.linalg.norm(np.cross(pts - T0[:3, 3], d), axis=1)
    assert off_line.max() < 1e-6
    # orientation held (pure translation)
    Rs = [dh.fk(q)[:3, :3] for t, q in client.fake.trace_since(t0)]
    assert max(np.abs(R - T0[:3, :3]).max() for R in Rs) < 1e-6


def test_servoj_tracks_and_stopj_halts(client):
    q0 = client.fake.q.copy()
    qs = [q0 + k * np.array([0.004, 0, 0, 0, 0, 0]) for k in range(1, 51)]
    s = client.run([us.servoj(q, 0.008) for q in qs])
    np.testing.assert_allclose(s["actual_q"], qs[-1], atol=1e-12)
    # a long movej stopped by a following stopj program: decelerates to rest short of the goal
    goal = q0 + np.array([1.5, 0, 0, 0, 0, 0])
    client.script.send(us.program([us.movej(goal, a=3.0, v=1.0)]))
    time.sleep(0.4)
    s = client.run([us.stopj(5.0)])
    assert np.abs(s["actual_qd"]).max() < 1e-9
    assert np.abs(s["actual_q"][0] - goal[0]) > 0.3


def test_rg2_tool_output_and_rg_grip(client):
    fake = client.fake
    s = client.run([us.set_tool_digital_out(0, True)])
    assert int(s["actual_digital_output_bits"]) >> 16 & 1
    deadline = time.monotonic() + 3.0
    while fake.rg2.moving:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    assert fake.rg2.width == pytest.approx(0.0)
    s = client.rtde.wait_for_state(client.rtde.wait_for_state(0).seq)  # a state after the stop
    assert s["tool_analog_input0"] == pytest.approx(fake.rg2.volts_closed)
    fake.rg2.object_width = 0.04
    s = client.run([us.rg_grip(0.08, 20), us.write_output_float_register(5, "rg_get_width()")])
    assert s["output_double_register_5"] == pytest.approx(80.0, abs=0.1)  # blocking: done
    s = client.run([us.rg_grip(0.0, 20), us.write_output_float_register(5, "rg_get_width()")])
    assert s["output_double_register_5"] == pytest.approx(40.0, abs=0.1)  # stopped on object


def test_script_errors_are_reported_and_do_not_move(client):
    q0 = client.fake.q.copy()
    bad = [us.program(["movej([0, 0, 0], a=1, v=1)"]), us.program(["launch_rockets(3)"]),
           "def broken():\n  movej([1,2\nend\n"]
    for k, script in enumerate(bad, start=1):
        client.script.send(script)
        deadline = time.monotonic() + 2.0
        while len(client.fake.errors) < k:
            assert time.monotonic() < deadline, client.fake.errors
            time.sleep(0.01)
    assert "6 finite values" in client.fake.errors[0]
    assert "unknown function launch_rockets" in client.fake.errors[1]
    assert "cannot parse" in client.fake.errors[2]
    np.testing.assert_array_equal(client.fake.q, q0)
    deadline = time.monotonic() + 1.0
    while len(client.rtde.messages) < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert any("launch_rockets" in m for m, _, _ in client.rtde.messages)


def test_parse_program_handles_lines_and_programs():
    progs = parse_program("set_tool_digital_out(0, True)\ndef a():\n  sleep(0.1)  # c\n"
                          "  movel(p[0.1, 0.2, 0.3, 0, 3.14, 0], a=1.2, v=0.25)\nend\n")
    assert [n for n, _ in progs] == ["line", "a"]
    assert [s.func.id for s in progs[1][1]] == ["sleep", "movel"]


def test_protective_stop_halts_and_refuses_programs(client):
    fake = client.fake
    goal = fake.q + np.array([1.0, 0, 0, 0, 0, 0])
    client.script.send(us.program([us.movej(goal, a=2.0, v=1.0)]))
    time.sleep(0.3)
    fake.protective_stop()
    time.sleep(0.05)
    s = client.rtde.latest()
    assert s["safety_mode"] == 3 and s["runtime_state"] == rtde.RUNTIME_PAUSED
    q_stop = fake.q.copy()
    client.script.send(us.program([us.movej(goal)]))
    time.sleep(0.2)
    np.testing.assert_array_equal(fake.q, q_stop)
    assert "refused" in fake.errors[-1]
    fake.clear_stop()
    s = client.run([us.movej(goal, a=2.0, v=1.0)])
    np.testing.assert_allclose(s["actual_q"], goal, atol=1e-9)


def test_command_line_prints_its_ports():
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "pushgrasp.hal.real.fake_controller"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert "RTDE on 127.0.0.1:" in line and "URScript on 127.0.0.1:" in line
        port = int(line.split("RTDE on 127.0.0.1:")[1].split(",")[0])
        with rtde.RTDEClient("127.0.0.1", port, timeout=2.0) as c:
            assert c.controller_version[0] == 5
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        proc.stdout.close()


def test_rg2_model():
    g = FakeRG2(object_width=0.03)
    g.command(0.0)
    for _ in range(1000):
        g.step(0.002)
    assert g.width == pytest.approx(0.03) and not g.moving
    g.command(0.11)
    for _ in range(1000):
        g.step(0.002)
    assert g.width == pytest.approx(0.11)
    assert g.volts == pytest.approx(g.volts_open)

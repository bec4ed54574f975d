"""The fake UR controller itself: URScript execution with the package's kinematics, RG2, CLI."""

from __future__ import annotations

import os
import socket
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pushgrasp.hal.fake.plant import KinematicPlant
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real import urscript as us
from pushgrasp.hal.real.fake_controller import (
    DEFAULT_Q0,
    FakeRG2,
    FakeURController,
    parse_program,
)
from pushgrasp.kinematics import dh

pytestmark = pytest.mark.usefixtures("no_leaked_threads")


class Client:
    """RTDE state + URScript channel to a fake, for driving it by hand."""

    def __init__(self, fake: FakeURController, frequency: float = 500.0) -> None:
        self.fake = fake
        self.rtde = rtde.RTDEClient("127.0.0.1", fake.rtde_port)
        self.rtde.connect()
        names = list(rtde.DEFAULT_OUTPUTS) + ["output_int_register_23", "output_double_register_5"]
        self.rtde.setup_outputs(names, frequency)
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
        assert len({a.rtde_port, a.script_port, a.dashboard_port}) == 3
        for srv in (a._rtde_server, a._script_server, a._dashboard_server):
            assert srv.getsockname()[0] == "127.0.0.1"


def test_fixed_ports_and_their_errors():
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    with FakeURController(rtde_port=port) as fake:
        assert fake.rtde_port == port and fake._rtde_server.getsockname() == ("127.0.0.1", port)
        with pytest.raises(OSError, match=f"cannot listen on 127.0.0.1:{port}"):
            FakeURController(rtde_port=port).start()  # taken by the first
        assert threading.active_count() < 50
    with pytest.raises(ValueError, match="dashboard_port=70000"):
        FakeURController(dashboard_port=70000)


class RawRTDE:
    """An RTDE connection that sends exactly the bytes a test gives it."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=2.0)
        self.reader = rtde.PacketReader()
        self.pending: list[tuple[int, bytes]] = []

    def request(self, ptype: int, payload: bytes = b"") -> bytes:
        self.sock.sendall(rtde.pack_packet(ptype, payload))
        return self.reply(ptype)

    def reply(self, ptype: int) -> bytes:
        deadline = time.monotonic() + 2.0
        while True:
            for i, (t, p) in enumerate(self.pending):
                if t == ptype:
                    del self.pending[i]
                    return p
            assert time.monotonic() < deadline, f"no {chr(ptype)} reply"
            self.pending += self.reader.feed(self.sock.recv(65536))

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def raw():
    with FakeURController() as fake:
        r = RawRTDE(fake.rtde_port)
        yield r, fake
        r.close()


def test_setup_accepts_a_trailing_comma_and_names_bad_fields(raw):
    r, fake = raw
    reply = r.request(rtde.CONTROL_PACKAGE_SETUP_OUTPUTS,
                      struct.pack(">d", 500.0) + b"timestamp,actual_q,")
    assert reply == b"\x01DOUBLE,VECTOR6D"
    reply = r.request(rtde.CONTROL_PACKAGE_SETUP_OUTPUTS,
                      struct.pack(">d", 500.0) + b"timestamp,,actual_q\xff,robot_mode")
    assert reply == b"\x00DOUBLE,NOT_FOUND,NOT_FOUND,INT32"
    assert r.request(rtde.CONTROL_PACKAGE_SETUP_OUTPUTS, b"\x00\x01") == b"\x00"  # no frequency
    reply = r.request(rtde.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", 1e6) + b"timestamp")
    assert reply[0] == 0  # faster than the controller
    assert r.request(rtde.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_3,") == \
        b"\x01INT32"
    assert not fake.errors


def test_input_recipes_take_one_id_per_request_even_when_refused(raw):
    r, fake = raw
    assert r.request(rtde.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_1")[0] == 1
    assert r.request(rtde.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_2,no_such,")[0] == 0
    assert r.request(rtde.CONTROL_PACKAGE_SETUP_INPUTS, b"")[0] == 0  # nothing asked: refused
    reply = r.request(rtde.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_3")
    assert reply == b"\x04INT32"  # the client's fourth request: id 4
    r.sock.sendall(rtde.pack_packet(rtde.DATA_PACKAGE, b"\x04" + struct.pack(">i", 7)))
    r.sock.sendall(rtde.pack_packet(rtde.DATA_PACKAGE, b"\x02" + struct.pack(">i", 9)))  # refused
    r.sock.sendall(rtde.pack_packet(rtde.DATA_PACKAGE, b"\x04\x00"))  # wrong size
    msg = [rtde.parse_text_message(r.reply(rtde.TEXT_MESSAGE))[0] for _ in range(2)]
    assert "unknown input recipe" in msg[0] and "needs" in msg[1]
    assert fake.input_values == {"input_int_register_3": 7}
    assert r.request(rtde.REQUEST_PROTOCOL_VERSION, b"\x00\x02") == b"\x01"  # still serving


def test_every_output_field_of_the_reported_version_streams(raw):
    r, fake = raw
    names = list(rtde.OUTPUT_FIELDS)
    reply = r.request(rtde.CONTROL_PACKAGE_SETUP_OUTPUTS,
                      struct.pack(">d", 10.0) + ",".join(names).encode() + b",")
    assert reply[0] == 1
    recipe = rtde.Recipe(1, tuple(names), tuple(reply[1:].decode().split(",")))
    assert r.request(rtde.CONTROL_PACKAGE_START) == b"\x01"
    values = recipe.decode(r.reply(rtde.DATA_PACKAGE))
    for name in ("actual_tool_accelerometer", "ft_raw_wrench", "payload", "payload_cog",
                 "payload_inertia", "output_bit_register_64", "input_bit_register_127"):
        assert name in values
    np.testing.assert_allclose(values["actual_q"], fake.q)
    assert values["robot_status_bits"] == rtde.ROBOT_STATUS_POWER_ON
    for name in ("standard_analog_output_mask", "standard_analog_output_type",
                 "standard_analog_output_0", "standard_analog_output_1"):
        assert name in rtde.INPUT_FIELDS


def test_configurable_outputs_and_status_bits(client):
    s = client.rtde.wait_for_state()
    rec = client.rtde.setup_inputs(["configurable_digital_output_mask",
                                    "configurable_digital_output"])
    client.rtde.send(rec, {"configurable_digital_output_mask": 0b101,
                           "configurable_digital_output": 0b001})
    deadline = time.monotonic() + 2.0
    while client.fake.digital_out >> 8 & 0xFF != 0b001:
        assert time.monotonic() < deadline, client.fake.errors
        time.sleep(0.01)
    with rtde.RTDEClient("127.0.0.1", client.fake.rtde_port) as c:
        c.setup_outputs(["robot_status_bits", "actual_digital_output_bits", "runtime_state"], 500)
        c.start()
        client.script.send(us.program(["sleep(0.5)"]))
        s = c.wait_for_state()
        while s["runtime_state"] != rtde.RUNTIME_PLAYING:
            s = c.wait_for_state(s.seq)
        assert s["robot_status_bits"] == rtde.ROBOT_STATUS_POWER_ON | \
            rtde.ROBOT_STATUS_PROGRAM_RUNNING
        assert int(s["actual_digital_output_bits"]) >> 8 & 0xFF == 0b001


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
    # the stream reaches the closed voltage (the client may still hold states built before
    # the stop when the machine is loaded, so read on until one is newer)
    s = client.rtde.wait_for_state(0)
    while s["tool_analog_input0"] != pytest.approx(fake.rg2.volts_closed):
        assert time.monotonic() < deadline, s["tool_analog_input0"]
        s = client.rtde.wait_for_state(s.seq)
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
    deadline = time.monotonic() + 3.0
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
        assert "dashboard on 127.0.0.1:" in line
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


class LaggingPlant(KinematicPlant):
    """A plant that reaches only half of each commanded step: measured != commanded."""

    def step(self, dt, q, qd, qdd):
        self._q = self._q + 0.5 * (np.asarray(q) - self._q)
        self._qd = np.asarray(qd, dtype=float) * 0.5
        self.rg2.step(dt)


def test_the_controller_reports_its_plant_not_its_command():
    plant = LaggingPlant(DEFAULT_Q0)
    with FakeURController(plant=plant) as fake:
        c = Client(fake)
        try:
            q1 = fake.q + np.array([0.2, 0, 0, 0, 0, 0])
            c.run([us.movej(q1, a=4.0, v=2.0), "sleep(0.1)"])
            s = c.rtde.latest()
            np.testing.assert_allclose(s["actual_q"], plant.q, atol=1e-12)
            np.testing.assert_allclose(s["actual_TCP_pose"], us.pose_to_vector(dh.fk(plant.q)),
                                       atol=1e-12)
            # halfway each tick: after 50 ticks at rest the plant sits on the goal
            np.testing.assert_allclose(plant.q, q1, atol=1e-9)
            assert fake.rg2 is plant.rg2
        finally:
            c.close()
    with pytest.raises(ValueError, match="rg2"):
        FakeURController(plant=plant, rg2=FakeRG2())


@pytest.mark.parametrize("bad", [{"rate": 0.0}, {"time_scale": 0.0},
                                 {"time_scale": float("nan")}])
def test_bad_rate_or_time_scale_is_one_clear_error(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        FakeURController(**bad)


def test_time_scale_runs_the_clock_and_scripts_faster():
    with FakeURController(time_scale=4.0, rate=125.0) as fake:
        c = Client(fake, 125.0)
        try:
            s0 = c.rtde.wait_for_state(0)
            w0 = time.monotonic()
            c.run(["sleep(2.0)"])  # two controller seconds
            wall = time.monotonic() - w0
            s1 = c.rtde.latest()
        finally:
            c.close()
    assert s1.timestamp - s0.timestamp >= 2.0
    n = s1.seq - s0.seq
    assert s1.timestamp - s0.timestamp == pytest.approx(n * 0.008, abs=1e-9)  # 125 Hz ticks
    assert wall < 1.5  # 0.5 s at time_scale 4; a loaded machine may lag, never reach 2 s


def test_contact_force_over_the_limit_is_a_protective_stop(client):
    fake = client.fake
    fake.force_limit = 100.0
    z0 = float(dh.fk(fake.q)[2, 3])
    fake.contact_surface_z = z0 + 0.001  # 20 N: below the limit
    time.sleep(0.05)
    assert fake.safety_mode == 1
    fake.contact_surface_z = z0 + 0.01  # 200 N
    deadline = time.monotonic() + 2.0
    while fake.safety_mode != 3:
        assert time.monotonic() < deadline, "no protective stop over the force limit"
        time.sleep(0.01)
    assert ("fault", "force_limit") in [(k, v) for _, k, v in fake.events]
    assert fake.runtime_state == rtde.RUNTIME_PAUSED


class FailingPlant(KinematicPlant):
    def step(self, dt, q, qd, qdd):
        raise RuntimeError("gearbox gone")


def test_a_failing_plant_is_a_robot_fault_not_a_dead_controller():
    with FakeURController(plant=FailingPlant(DEFAULT_Q0)) as fake:
        c = Client(fake)
        try:
            s0 = c.rtde.wait_for_state(0)
            s1 = c.rtde.wait_for_state(s0.seq + 10)  # the clock and the stream go on
            assert s1["safety_mode"] == 9
            faults = [(k, v) for _, k, v in fake.events if k == "fault"]
            assert faults == [("fault", "plant: gearbox gone")]  # recorded once
        finally:
            c.close()

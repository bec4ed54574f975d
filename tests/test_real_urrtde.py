"""The fake controller as the ecosystem's own client sees it: SDU Robotics' ``ur_rtde``
(PyPI ``ur-rtde``) against the fake on loopback, at UR's standard ports.

``ur_rtde`` holds the GIL while it waits for the controller, so each client runs in a child
Python process (which also keeps a client crash out of pytest) and prints its readings as JSON;
the fake runs here, where its state is the oracle.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from pushgrasp.hal.real import rtde
from pushgrasp.hal.real import urscript as us
from pushgrasp.hal.real.fake_controller import STANDARD_PORTS, FakeURController
from pushgrasp.kinematics import dh

if importlib.util.find_spec("rtde_receive") is None:
    pytest.skip("ur-rtde is not installed: PyPI has no ur-rtde wheel for this platform, so the "
                "interoperability tests with ur_rtde are skipped", allow_module_level=True)

pytestmark = pytest.mark.usefixtures("no_leaked_threads")

Q1 = np.array([0.3, -1.7, 1.6, -1.4, -1.571, 0.5])


def run_client(code: str, timeout: float = 60.0) -> dict:
    """Run ``code`` (which ends by printing one JSON line) in a child Python; its result."""
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, f"ur_rtde client failed ({proc.returncode}):\n{proc.stderr}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture
def fake():
    with FakeURController(**STANDARD_PORTS) as f:
        yield f


def move_fake(fake: FakeURController, q: np.ndarray) -> None:
    """Move the fake's arm with a URScript movej from our own channel and wait for it."""
    ch = us.ScriptChannel("127.0.0.1", fake.script_port)
    ch.connect()
    try:
        ch.send(us.program([us.movej(q, a=3.0, v=3.0)]))
        deadline = time.monotonic() + 10.0
        while np.abs(fake.q - q).max() > 1e-9 or fake.runtime_state != rtde.RUNTIME_STOPPED:
            assert time.monotonic() < deadline, f"movej did not finish: {fake.errors}"
            time.sleep(0.01)
    finally:
        ch.disconnect()


RECEIVE = """
import json, time, csv
import rtde_receive
r = rtde_receive.RTDEReceiveInterface("127.0.0.1", {frequency}, {variables})
r.startFileRecording({path!r}, ["timestamp"])
time.sleep(0.5)
r.stopFileRecording()
out = dict(q=r.getActualQ(), pose=r.getActualTCPPose(), t=r.getTimestamp(),
           robot_mode=r.getRobotMode(), safety_mode=r.getSafetyMode(),
           runtime=r.getRuntimeState(), status=r.getRobotStatus(),
           protective=r.isProtectiveStopped(), emergency=r.isEmergencyStopped(),
           connected=r.isConnected())
r.disconnect()
print(json.dumps(out))
"""


def recorded_timestamps(path) -> np.ndarray:
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return np.array([float(r["timestamp"]) for r in rows])


def check_receive(fake: FakeURController, out: dict, path, variables) -> None:
    assert out["connected"]
    np.testing.assert_allclose(out["q"], Q1, atol=1e-12)
    np.testing.assert_allclose(out["pose"], us.pose_to_vector(dh.fk(Q1)), atol=1e-9)
    assert 0 < out["t"] <= fake.timestamp
    assert out["robot_mode"] == rtde.ROBOT_MODE_RUNNING and out["safety_mode"] == 1
    assert out["runtime"] == rtde.RUNTIME_STOPPED
    assert out["status"] & rtde.ROBOT_STATUS_POWER_ON  # powered, as robot_mode says
    assert not out["protective"] and not out["emergency"]
    frequency, names = fake.output_setups[-1]
    assert frequency == 500.0  # an e-Series rate: ur_rtde read the version as 5.x
    assert set(variables) <= set(names)
    # the recording samples what the client received: controller ticks of 2 ms, in order
    # (how many arrive per second depends on the machine's load; measured, not asserted)
    ts = recorded_timestamps(path)
    assert len(ts) > 20 and np.all(np.diff(ts) >= 0) and ts[-1] > ts[0]
    np.testing.assert_allclose(ts / 0.002, np.round(ts / 0.002), atol=1e-6)


def test_receive_interface_default_recipe_streams_500hz_and_matches_the_fake(fake, tmp_path):
    move_fake(fake, Q1)
    path = tmp_path / "rec.csv"
    out = run_client(RECEIVE.format(frequency=-1.0, variables=[], path=str(path)))
    # ur_rtde's default recipe for 5.x, including the fields of later 5.x versions
    check_receive(fake, out, path, ["timestamp", "actual_q", "actual_TCP_pose", "robot_mode",
                                    "actual_tool_accelerometer", "ft_raw_wrench", "payload",
                                    "payload_cog", "payload_inertia", "robot_status_bits"])
    assert not fake.errors


def test_receive_interface_explicit_recipe(fake, tmp_path):
    move_fake(fake, Q1)
    path = tmp_path / "rec.csv"
    variables = ["timestamp", "actual_q", "actual_TCP_pose", "robot_mode", "safety_mode",
                 "runtime_state", "robot_status_bits", "safety_status_bits"]
    out = run_client(RECEIVE.format(frequency=500.0, variables=variables, path=str(path)))
    check_receive(fake, out, path, variables)


def test_receive_interface_sees_a_protective_stop(fake, tmp_path):
    move_fake(fake, Q1)
    fake.protective_stop()
    out = run_client(RECEIVE.format(frequency=-1.0, variables=[], path=str(tmp_path / "r.csv")))
    assert out["protective"] and out["safety_mode"] == 3 and not out["emergency"]
    assert out["runtime"] == rtde.RUNTIME_PAUSED


def test_io_interface_outputs_slider_and_registers_reach_the_fake(fake):
    out = run_client("""
        import json, time
        import rtde_io
        io = rtde_io.RTDEIOInterface("127.0.0.1")
        ok = [io.setStandardDigitalOut(3, True), io.setToolDigitalOut(1, True),
              io.setConfigurableDigitalOut(2, True), io.setSpeedSlider(0.5),
              io.setInputIntRegister(18, 42), io.setInputDoubleRegister(19, 1.5),
              io.setAnalogOutputVoltage(0, 0.3), io.setStandardDigitalOut(5, True),
              io.setStandardDigitalOut(5, False)]
        time.sleep(0.3)
        io.disconnect()
        print(json.dumps(ok))
    """)
    assert all(out)
    assert fake.digital_out == 1 << 3 | 1 << (8 + 2) | 1 << (16 + 1)
    assert fake.speed_scaling == pytest.approx(0.5)
    assert fake.input_values["input_int_register_18"] == 42  # not 19: recipe ids line up
    assert "input_int_register_19" not in fake.input_values
    assert fake.input_values["input_double_register_19"] == pytest.approx(1.5)
    assert fake.analog_out[0] == pytest.approx(3.0) and fake.analog_out_voltage[0]
    assert not fake.errors
    # and the fake streams them back as a controller does
    with rtde.RTDEClient("127.0.0.1", fake.rtde_port) as c:
        c.setup_outputs(["actual_digital_output_bits", "input_int_register_18",
                         "standard_analog_output0", "analog_io_types", "speed_scaling"], 125)
        c.start()
        s = c.wait_for_state()
    assert s["actual_digital_output_bits"] == fake.digital_out
    assert s["input_int_register_18"] == 42 and s["standard_analog_output0"] == pytest.approx(3.0)
    assert s["analog_io_types"] == 4 and s["speed_scaling"] == pytest.approx(0.5)


def test_dashboard_client_power_brakes_modes_and_protective_stop():
    with FakeURController(powered=False, unlock_wait=60.0, **STANDARD_PORTS) as fake:
        out = run_client("""
            import json
            import dashboard_client
            d = dashboard_client.DashboardClient("127.0.0.1")
            d.connect()
            modes = [d.robotmode()]
            d.powerOn()
            modes.append(d.robotmode())
            d.brakeRelease()
            modes.append(d.robotmode())
            out = dict(connected=d.isConnected(), modes=modes, safety=d.safetystatus(),
                       program=d.programState(), version=d.polyscopeVersion())
            d.disconnect()
            print(json.dumps(out))
        """)
        assert out["connected"]
        assert out["modes"] == ["Robotmode: POWER_OFF", "Robotmode: IDLE", "Robotmode: RUNNING"]
        assert fake.robot_mode == rtde.ROBOT_MODE_RUNNING
        assert out["safety"] == "Safetystatus: NORMAL"
        assert out["program"].startswith("STOPPED")
        assert out["version"].startswith("5.11.1")
        fake.protective_stop()
        unlock = """
            import json
            import dashboard_client
            d = dashboard_client.DashboardClient("127.0.0.1")
            d.connect()
            try:
                d.unlockProtectiveStop()
                result = "unlocked"
            except Exception as exc:
                result = str(exc)
            out = dict(result=result, safety=d.safetystatus())
            d.disconnect()
            print(json.dumps(out))
        """
        early = run_client(unlock)
        assert "Cannot unlock protective stop until 5s" in early["result"]  # too early
        assert early["safety"] == "Safetystatus: PROTECTIVE_STOP" and fake.safety_mode == 3
        fake.unlock_wait = 0.0  # the wait is over (its timing: test_real_dashboard.py)
        late = run_client(unlock)
        assert late == {"result": "unlocked", "safety": "Safetystatus: NORMAL"}
        assert fake.safety_mode == 1


def test_receive_io_and_dashboard_clients_against_the_twin():
    """The digital twin (MuJoCo plant) as ur_rtde sees it: RTDEReceiveInterface reads MuJoCo's
    arm, RTDEIOInterface's tool output closes MuJoCo's RG2 fingers, DashboardClient reads the
    modes and powers the arm off and on."""
    from pushgrasp.hal.twin.cell import TwinCell
    from pushgrasp.hal.twin.config import TwinConfig

    with TwinCell(TwinConfig(time_scale=4.0, **STANDARD_PORTS), seed=0) as cell:
        out = run_client("""
            import json, time
            import dashboard_client, rtde_io, rtde_receive
            r = rtde_receive.RTDEReceiveInterface("127.0.0.1", 500.0, [])
            io = rtde_io.RTDEIOInterface("127.0.0.1")
            ok = io.setToolDigitalOut(0, True)
            time.sleep(0.5)
            state = dict(q=r.getActualQ(), pose=r.getActualTCPPose(), ok=ok,
                         tool_bits=r.getActualDigitalOutputBits())
            io.disconnect()
            r.disconnect()
            d = dashboard_client.DashboardClient("127.0.0.1")
            d.connect()
            state["modes"] = [d.robotmode()]
            d.powerOff()
            state["modes"].append(d.robotmode())
            d.powerOn()
            d.brakeRelease()
            state["modes"].append(d.robotmode())
            state["safety"] = d.safetystatus()
            d.disconnect()
            print(json.dumps(state))
        """)
        with cell.controller.lock:
            q_sim = cell.world.data.qpos[:6].copy()
            T_sim = cell.world.arm.tcp_pose()
            width = cell.world.finger_width
    assert out["ok"]
    np.testing.assert_allclose(out["q"], q_sim, atol=1e-4)  # the arm holds still: MuJoCo's
    np.testing.assert_allclose(out["pose"], us.pose_to_vector(T_sim), atol=1e-4)
    assert out["tool_bits"] >> 16 & 1  # tool output 0 high ...
    assert width < 1e-3  # ... closed MuJoCo's fingers
    assert out["modes"] == ["Robotmode: RUNNING", "Robotmode: POWER_OFF", "Robotmode: RUNNING"]
    assert out["safety"] == "Safetystatus: NORMAL"

"""RTDE protocol 2: codec round trips, robustness to malformed bytes, client against the fake."""

from __future__ import annotations

import socket
import struct
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pushgrasp.hal.interfaces import HardwareError, HardwareTimeout, NotConnected
from pushgrasp.hal.real import rtde
from pushgrasp.hal.real.fake_controller import FakeURController

pytestmark = pytest.mark.usefixtures("no_leaked_threads")


@pytest.fixture
def fake():
    with FakeURController() as f:
        yield f


# --------------------------------------------------------------------------------------------
# Codec
# --------------------------------------------------------------------------------------------

_VALUE = {
    "DOUBLE": st.floats(allow_nan=False, width=64),
    "UINT64": st.integers(0, 2**64 - 1),
    "UINT32": st.integers(0, 2**32 - 1),
    "INT32": st.integers(-(2**31), 2**31 - 1),
    "UINT8": st.integers(0, 255),
    "BOOL": st.booleans(),
    "VECTOR3D": st.lists(st.floats(allow_nan=False, width=64), min_size=3, max_size=3),
    "VECTOR6D": st.lists(st.floats(allow_nan=False, width=64), min_size=6, max_size=6),
    "VECTOR6INT32": st.lists(st.integers(-(2**31), 2**31 - 1), min_size=6, max_size=6),
    "VECTOR6UINT32": st.lists(st.integers(0, 2**32 - 1), min_size=6, max_size=6),
}


@st.composite
def recipe_and_values(draw):
    types = draw(st.lists(st.sampled_from(sorted(rtde.TYPE_FORMATS)), min_size=1, max_size=8))
    names = [f"f{i}" for i in range(len(types))]
    values = {n: draw(_VALUE[t]) for n, t in zip(names, types, strict=True)}
    return rtde.Recipe(draw(st.integers(1, 255)), tuple(names), tuple(types)), values


@given(recipe_and_values())
@settings(max_examples=200, deadline=None)
def test_every_field_type_round_trips(rv):
    recipe, values = rv
    payload = recipe.encode(values)
    assert len(payload) == recipe.size
    packet = rtde.pack_packet(rtde.DATA_PACKAGE, payload)
    assert struct.unpack(">H", packet[:2])[0] == len(packet)  # size includes the header
    [(ptype, body)] = rtde.PacketReader().feed(packet)
    assert ptype == ord("U")
    decoded = recipe.decode(body)
    for name, type_name in zip(recipe.names, recipe.types, strict=True):
        if type_name in rtde.VECTOR_TYPES:
            np.testing.assert_array_equal(decoded[name], np.asarray(values[name]))
        else:
            assert decoded[name] == values[name]


def test_wire_format_matches_hand_packed_bytes():
    # 'V' request for protocol 2: size 5 (3 header + uint16), type 0x56, big-endian version.
    assert rtde.pack_packet(rtde.REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2)) == \
        b"\x00\x05V\x00\x02"
    r = rtde.Recipe(3, ("timestamp", "robot_mode", "actual_q"), ("DOUBLE", "INT32", "VECTOR6D"))
    payload = r.encode({"timestamp": 1.5, "robot_mode": 7, "actual_q": np.arange(6.0)})
    assert payload == b"\x03" + struct.pack(">di6d", 1.5, 7, 0, 1, 2, 3, 4, 5)


def test_text_message_round_trip():
    payload = rtde.pack_text_message("hello robot", "tester", 2)
    assert rtde.parse_text_message(payload) == ("hello robot", "tester", 2)


def test_setup_reply_reports_unknown_and_in_use_fields_by_name():
    reply = b"\x01DOUBLE,NOT_FOUND,VECTOR6D,NOT_FOUND"
    with pytest.raises(rtde.UnknownField) as e:
        rtde.parse_setup_reply(reply, ["timestamp", "actual_qq", "actual_q", "bogus"], "output")
    assert e.value.names == ["actual_qq", "bogus"]
    assert "actual_qq" in str(e.value) and "bogus" in str(e.value)
    with pytest.raises(rtde.FieldInUse, match="input_int_register_0"):
        rtde.parse_setup_reply(b"\x00IN_USE", ["input_int_register_0"], "input")


# --------------------------------------------------------------------------------------------
# Robustness of the decoders (hypothesis): only HardwareError, never struct.error & co.
# --------------------------------------------------------------------------------------------


@given(st.binary(max_size=300), st.integers(1, 50))
@settings(max_examples=400, deadline=None)
def test_packet_reader_random_bytes_give_protocol_errors_only(data, chunk):
    reader = rtde.PacketReader()
    try:
        for i in range(0, len(data), chunk):
            for ptype, _payload in reader.feed(data[i:i + chunk]):
                assert ptype in rtde.PACKET_TYPES
    except rtde.RTDEProtocolError as exc:
        assert "RTDE" in str(exc)


@given(st.binary(max_size=120))
@settings(max_examples=400, deadline=None)
def test_payload_decoders_random_bytes_give_hardware_errors_only(data):
    recipe = rtde.Recipe(1, ("timestamp", "actual_q", "robot_mode"),
                         ("DOUBLE", "VECTOR6D", "INT32"))
    for decode in (recipe.decode, rtde.parse_text_message,
                   lambda d: rtde.parse_setup_reply(d, ["a", "b"], "output")):
        try:
            decode(data)
        except HardwareError:
            pass


def test_wrong_size_and_unknown_type_are_named():
    with pytest.raises(rtde.RTDEProtocolError, match="less than its own 3-byte header"):
        rtde.PacketReader().feed(b"\x00\x01U")
    with pytest.raises(rtde.RTDEProtocolError, match="unknown RTDE packet type 0x7a"):
        rtde.PacketReader().feed(b"\x00\x04z\x00")
    r = rtde.Recipe(1, ("timestamp",), ("DOUBLE",))
    with pytest.raises(rtde.RTDEProtocolError, match="has 5 bytes.*needs 9"):
        r.decode(b"\x01" + b"\x00" * 4)


# --------------------------------------------------------------------------------------------
# Client over the wire: a scripted server sends arbitrary bytes
# --------------------------------------------------------------------------------------------


class RawServer:
    """Loopback server that answers the first request with ``reply`` bytes, then stays silent
    (or closes if ``close``)."""

    def __init__(self, reply: bytes, close: bool = False) -> None:
        self.reply, self.close_after = reply, close
        self.server = socket.socket()
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(1)
        self.server.settimeout(2.0)
        self.port = self.server.getsockname()[1]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            conn, _ = self.server.accept()
        except OSError:
            return
        conn.settimeout(0.05)
        try:
            try:
                conn.recv(100)
            except TimeoutError:
                pass
            if self.reply:
                conn.sendall(self.reply)
            if not self.close_after:
                self.stop.wait(3.0)
        except OSError:
            pass
        finally:
            conn.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.server.close()
        self.thread.join(timeout=3.0)


@given(st.binary(min_size=0, max_size=80), st.booleans())
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_client_handshake_with_random_replies_fails_cleanly_and_quickly(data, close):
    with RawServer(data, close=close) as srv:
        client = rtde.RTDEClient("127.0.0.1", srv.port, timeout=0.3, connect_timeout=1.0)
        t0 = time.monotonic()
        try:
            client.connect()
        except HardwareError:
            pass
        else:  # the random bytes happened to be a valid V + v exchange: fine, then close
            assert client.controller_version is not None
        finally:
            client.disconnect()
        assert time.monotonic() - t0 < 1.5


def test_truncated_packet_then_close_is_a_connection_lost():
    with RawServer(b"\x00\x10V\x01", close=True) as srv:
        client = rtde.RTDEClient("127.0.0.1", srv.port, timeout=1.0)
        with pytest.raises(rtde.ConnectionLost, match="middle of a packet"):
            client.connect()
        client.disconnect()


def test_silent_controller_times_out():
    with RawServer(b"") as srv:
        client = rtde.RTDEClient("127.0.0.1", srv.port, timeout=0.3)
        t0 = time.monotonic()
        with pytest.raises(HardwareTimeout, match="no reply"):
            client.connect()
        assert time.monotonic() - t0 < 1.0
        client.disconnect()


def test_unreachable_controller_is_a_clear_error():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    with pytest.raises(HardwareError, match="cannot connect.*rtde_port"):
        rtde.RTDEClient("127.0.0.1", port).connect()


# --------------------------------------------------------------------------------------------
# Client against the fake controller
# --------------------------------------------------------------------------------------------


def test_handshake_outputs_stream_and_pause(fake):
    with rtde.RTDEClient("127.0.0.1", fake.rtde_port, timeout=1.0) as c:
        assert c.controller_version == (5, 11, 1, 108318)
        recipe = c.setup_outputs(rtde.DEFAULT_OUTPUTS, 500.0)
        assert recipe.types[rtde.DEFAULT_OUTPUTS.index("actual_q")] == "VECTOR6D"
        with pytest.raises(HardwareTimeout):
            c.wait_for_state(0, timeout=0.1)  # not started: nothing streams
        c.start()
        s1 = c.wait_for_state(0, timeout=1.0)
        s2 = c.wait_for_state(s1.seq, timeout=1.0)
        assert s2.timestamp > s1.timestamp
        np.testing.assert_allclose(s2["actual_q"], fake.q, atol=1e-12)
        assert s2["robot_mode"] == 7 and s2["safety_mode"] == 1
        c.pause()
        time.sleep(0.05)
        n = c.packets_received
        time.sleep(0.1)
        assert c.packets_received <= n + 1
        assert c.latest().seq == c.packets_received
    with pytest.raises(NotConnected):
        c.latest()


def test_unknown_output_names_are_reported_by_name(fake):
    with rtde.RTDEClient("127.0.0.1", fake.rtde_port) as c:
        with pytest.raises(rtde.UnknownField) as e:
            c.setup_outputs(["timestamp", "actual_joint_angles", "actual_q", "tool_width"])
        assert e.value.names == ["actual_joint_angles", "tool_width"]


def test_input_recipe_round_trip_and_in_use(fake):
    with rtde.RTDEClient("127.0.0.1", fake.rtde_port) as a, \
            rtde.RTDEClient("127.0.0.1", fake.rtde_port) as b:
        rin = a.setup_inputs(["input_double_register_0", "input_int_register_1"])
        a.setup_outputs(["timestamp", "input_double_register_0", "input_int_register_1"], 500)
        a.start()
        a.send(rin, {"input_double_register_0": 0.125, "input_int_register_1": -7})
        deadline = time.monotonic() + 3.0
        s = a.latest() if a.packets_received else a.wait_for_state(0)
        while s["input_double_register_0"] != 0.125 and time.monotonic() < deadline:
            s = a.wait_for_state(s.seq)
        assert s["input_double_register_0"] == 0.125 and s["input_int_register_1"] == -7
        with pytest.raises(rtde.FieldInUse) as e:
            b.setup_inputs(["input_int_register_1", "input_int_register_2"])
        assert e.value.names == ["input_int_register_1"]
        with pytest.raises(rtde.UnknownField, match="speed_slider"):
            b.setup_inputs(["speed_slider"])


def test_garbage_on_the_stream_gives_a_protocol_error_quickly(fake):
    with rtde.RTDEClient("127.0.0.1", fake.rtde_port, timeout=1.0) as c:
        c.setup_outputs(["timestamp"], 500)
        c.start()
        c.wait_for_state(0)
        fake.inject_garbage(data=b"\x00\x02zzzz")  # size 2 < 3: corrupt
        t0 = time.monotonic()
        with pytest.raises(rtde.RTDEProtocolError, match="corrupt"):
            for _ in range(100):
                c.wait_for_state(c.packets_received, timeout=0.5)
        assert time.monotonic() - t0 < 0.5


def test_stalled_stream_raises_timeout_and_stale_state_is_refused(fake):
    with rtde.RTDEClient("127.0.0.1", fake.rtde_port, timeout=0.3) as c:
        c.setup_outputs(["timestamp", "actual_q"], 500)
        c.start()
        c.wait_for_state(0)
        fake.stall(stream=True)
        time.sleep(0.05)
        seq = c.packets_received
        with pytest.raises(HardwareTimeout, match="no new state"):
            c.wait_for_state(seq, timeout=0.2)
        with pytest.raises(HardwareTimeout, match="stopped streaming"):
            c.latest(max_age=0.1)
        with pytest.raises(HardwareTimeout, match="no reply"):
            c.pause()
        fake.resume()
        assert c.wait_for_state(seq, timeout=1.0).seq > seq


def test_dropped_connection_raises_then_reconnect_works(fake):
    c = rtde.RTDEClient("127.0.0.1", fake.rtde_port, timeout=0.5)
    c.connect()
    c.setup_outputs(["timestamp"], 500)
    c.start()
    c.wait_for_state(0)
    fake.drop_connections()
    with pytest.raises(rtde.ConnectionLost, match="closed the connection"):
        for _ in range(100):
            c.wait_for_state(c.packets_received, timeout=0.5)
    assert not c.is_connected
    c.connect()  # reconnects (the broken socket is closed first)
    assert c.is_connected
    c.setup_outputs(["timestamp"], 500)
    c.start()
    assert c.wait_for_state(0).seq >= 1
    c.disconnect()


def test_text_messages_from_the_controller_are_kept(fake):
    with rtde.RTDEClient("127.0.0.1", fake.rtde_port) as c:
        c.setup_outputs(["timestamp"], 500)
        c.start()
        c.wait_for_state(0)
        c.send_message("from the client")
        fake._script_error("something went wrong")
        deadline = time.monotonic() + 3.0  # both ways: the threads may lag on a loaded machine
        while (not c.messages or "from the client" not in fake.messages) and \
                time.monotonic() < deadline:
            time.sleep(0.01)
        assert c.messages[-1][0] == "something went wrong"
        assert "from the client" in fake.messages


def test_random_bytes_injected_into_a_running_stream_never_hang_or_crash():
    """Whatever bytes land in the stream, the client either keeps delivering valid states or
    raises a HardwareError within a bounded time."""
    with FakeURController() as fake:

        @given(st.binary(min_size=1, max_size=64))
        @settings(max_examples=15, deadline=None,
                  suppress_health_check=[HealthCheck.too_slow])
        def inject(garbage):
            with rtde.RTDEClient("127.0.0.1", fake.rtde_port, timeout=0.5) as c:
                c.setup_outputs(["timestamp", "actual_q", "robot_mode"], 500)
                c.start()
                s = c.wait_for_state(0)
                fake.inject_garbage(data=garbage)
                t0 = time.monotonic()
                try:
                    while time.monotonic() - t0 < 0.6:
                        s2 = c.wait_for_state(s.seq, timeout=0.3)
                        assert s2.timestamp > s.timestamp and s2["robot_mode"] == 7
                        s = s2
                        c.latest(max_age=0.3)
                except HardwareError:
                    pass
                assert time.monotonic() - t0 < 1.5

        inject()

"""The fake controller's dashboard server (port 29999 on a real controller).

Mixed into :class:`~pushgrasp.hal.fake.controller.FakeURController`; it answers with the
reply strings of a UR e-Series dashboard server (:mod:`pushgrasp.hal.real.dashboard`) and changes
the fake's state as the real one does:

* ``power on``: power off -> idle; ``power off``: any -> power off (the program stops);
  ``brake release``: power on / idle -> running. Each answers as the controller does even when
  it changes nothing (e.g. ``brake release`` while powered off).
* ``play`` runs the loaded program file (``load <name>`` of ``program_files``); it fails
  (``Failed to execute: play``) with nothing loaded, the robot not running or during a stop.
  ``stop`` stops any program; ``pause`` pauses a playing one.
* ``unlock protective stop``: during a protective stop, refused with UR's "Cannot unlock ...
  5s ..." reply until ``unlock_wait`` (UR: 5 s) of controller time after the stop (wall
  time times the controller's ``time_scale``: the stepped clock falls behind on a starved
  machine), then the stop is released and the runtime state becomes stopped (the
  interrupted program is dropped, not resumed). Outside a protective stop it answers
  "Protective stop releasing" and changes nothing (choice: the controller's reply there is
  undocumented).
* ``robotmode``, ``safetymode``, ``safetystatus``, ``programState``, ``running``,
  ``get loaded program``, ``PolyscopeVersion``, ``get robot model``, ``get serial number``,
  ``is in remote control`` (always true), ``close safety popup``, ``close popup``,
  ``popup <text>``, ``addToLog <text>``, ``isProgramSaved``, ``quit``.
* Anything else gets ``could not understand: '<line>'``; a line over 4096 bytes without a
  newline gets the same answer and is dropped, bytes that are not UTF-8 are replaced. Commands
  are case-insensitive, as on the controller.
"""

from __future__ import annotations

import logging
import time

from pushgrasp.hal.fake.state import ControllerState
from pushgrasp.hal.real import dashboard as db
from pushgrasp.hal.real import rtde

log = logging.getLogger(__name__)


class FakeDashboardServer(ControllerState):
    """Dashboard server behaviour of the fake controller (a mixin; see module docstring)."""

    def _serve_dashboard(self, conn) -> None:
        buffer = b""
        try:
            if not conn.send((db.WELCOME + "\n").encode()):
                return
            for data in conn.chunks(self._stop, 4096):
                buffer += data
                while b"\n" in buffer:
                    raw, buffer = buffer.split(b"\n", 1)
                    line = raw.decode("utf-8", "replace").strip("\r\x00 ")
                    reply = self._dashboard_reply(line)
                    if not conn.send((reply + "\n").encode()):
                        return
                    if reply == db.DISCONNECTED:
                        return
                if len(buffer) > db.MAX_LINE:
                    text = buffer[:40].decode("utf-8", "replace")
                    buffer = b""
                    if not conn.send(f"{db.NOT_UNDERSTOOD}'{text}...'\n".encode()):
                        return
        finally:
            self._forget(conn)

    def _dashboard_reply(self, line: str) -> str:
        """The controller's answer to one command line (and its effect on the fake)."""
        cmd = line.lower()
        with self._lock:
            self.dashboard_log.append(line)
            self.dashboard_times.append(time.monotonic())
            playing = self.runtime_state == rtde.RUNTIME_PLAYING
            name = self.loaded_program or "<unnamed>"
            if cmd == "power on":
                if self.robot_mode == rtde.ROBOT_MODE_POWER_OFF:
                    self.robot_mode = rtde.ROBOT_MODE_IDLE
                return db.POWERING_ON
            if cmd == "power off":
                self.robot_mode = rtde.ROBOT_MODE_POWER_OFF
                self._halt(rtde.RUNTIME_STOPPED)
                return db.POWERING_OFF
            if cmd == "brake release":
                if self.robot_mode in (rtde.ROBOT_MODE_POWER_ON, rtde.ROBOT_MODE_IDLE):
                    self.robot_mode = rtde.ROBOT_MODE_RUNNING
                return db.BRAKE_RELEASING
            if cmd == "robotmode":
                return f"Robotmode: {db.ROBOT_MODES.get(self.robot_mode, 'NO_CONTROLLER')}"
            if cmd in ("safetymode", "safetystatus"):
                label = "Safetymode" if cmd == "safetymode" else "Safetystatus"
                return f"{label}: {db.SAFETY_STATUSES.get(self.safety_mode, 'FAULT')}"
            if cmd == "programstate":
                state = {rtde.RUNTIME_PLAYING: "PLAYING", rtde.RUNTIME_PAUSED: "PAUSED",
                         rtde.RUNTIME_PAUSING: "PAUSED"}.get(self.runtime_state, "STOPPED")
                return f"{state} {name}"
            if cmd == "running":
                return f"Program running: {str(playing).lower()}"
            if cmd.startswith("load "):
                program = line[5:].strip()
                if program not in self.program_files:
                    return f"{db.FILE_NOT_FOUND}{program}"
                self.loaded_program = program
                return f"{db.LOADING_PROGRAM}{program}"
            if cmd == "get loaded program":
                return f"Loaded program: {self.loaded_program}" if self.loaded_program \
                    else "No program loaded"
            if cmd == "play":
                if self.loaded_program is None or self.robot_mode != rtde.ROBOT_MODE_RUNNING \
                        or self.safety_mode not in rtde.SAFE_SAFETY_MODES:
                    return f"{db.FAILED}play"
                self._load_script(self.program_files[self.loaded_program])
                return db.STARTING_PROGRAM if self.runtime_state == rtde.RUNTIME_PLAYING \
                    else f"{db.FAILED}play"
            if cmd == "stop":
                self._halt(rtde.RUNTIME_STOPPED)
                return db.STOPPED
            if cmd == "pause":
                if not playing:
                    return f"{db.FAILED}pause"
                self._halt(rtde.RUNTIME_PAUSED)
                return db.PAUSING_PROGRAM
            if cmd == "unlock protective stop":
                return self._unlock_protective_stop()
            if cmd == "close safety popup":
                return db.CLOSING_SAFETY_POPUP
            if cmd == "close popup":
                return db.CLOSING_POPUP
            if cmd.startswith("popup "):
                self.popups.append(line[6:])
                return "showing popup"
            if cmd.startswith("addtolog "):
                self.messages.append(line[9:])
                return "Added log message"
            if cmd == "isprogramsaved":
                return f"true {name}"
            if cmd == "polyscopeversion":
                return "URSoftware " + ".".join(map(str, self.version)) + " (fake controller)"
            if cmd == "get robot model":
                return "UR5"
            if cmd == "get serial number":
                return "20000000000"
            if cmd == "is in remote control":
                return "true"
            if cmd == "quit":
                return db.DISCONNECTED
        return f"{db.NOT_UNDERSTOOD}'{line}'"

    def _unlock_protective_stop(self) -> str:
        if self.safety_mode != 3:
            return db.UNLOCKING
        since = (time.monotonic() - (self.protective_stop_wall or 0.0)) * self.time_scale
        if since < self.unlock_wait:
            return db.UNLOCK_TOO_EARLY
        self.safety_mode = 1
        self.runtime_state = rtde.RUNTIME_STOPPED
        self.events.append((self.timestamp, "unlock", since))
        return db.UNLOCKING

"""The fake controller's URScript server (the secondary interface, port 30002 on a controller).

Mixed into :class:`~pushgrasp.hal.fake.controller.FakeURController`. Text arrives as
``def name(): ... end`` programs or single lines; each complete one replaces the running program,
as on a controller, and is refused unless the robot is running (powered, brakes released) and not
stopped. A program is "compiled" first: a parse error or a function the interpreter does not know
is a script error (logged, kept in ``errors`` and sent as an RTDE text message, as a controller
reports it) and nothing runs.
"""

from __future__ import annotations

import logging

from pushgrasp.hal.fake.connections import ClientConnection
from pushgrasp.hal.fake.script import Program, ScriptError, call_name, parse_program
from pushgrasp.hal.fake.state import ControllerState
from pushgrasp.hal.real import rtde

log = logging.getLogger(__name__)


class ScriptServer(ControllerState):
    """Receiving, checking and loading URScript programs (a mixin; see module docstring)."""

    def _serve_script(self, conn: ClientConnection) -> None:
        buffer = ""
        try:
            for data in conn.chunks(self._stop):
                buffer += data.decode("utf-8", "replace")
                buffer = self._consume_scripts(buffer)
        finally:
            self._forget(conn)

    def _consume_scripts(self, buffer: str) -> str:
        """Run every complete program in ``buffer``; return the incomplete rest."""
        while True:
            stripped = buffer.lstrip()
            if not stripped:
                return ""
            if stripped.startswith("def "):
                lines = stripped.split("\n")
                end = next((k for k, ln in enumerate(lines) if ln.rstrip() == "end"), None)
                if end is None or end == len(lines) - 1 and not stripped.endswith("\n"):
                    return stripped
                text = "\n".join(lines[:end + 1]) + "\n"
                buffer = "\n".join(lines[end + 1:])
            else:
                if "\n" not in stripped:
                    return stripped
                text, buffer = stripped.split("\n", 1)
                text += "\n"
            self._load_script(text)

    def _load_script(self, text: str) -> None:
        with self._lock:
            if self.safety_mode not in rtde.SAFE_SAFETY_MODES:
                self.scripts.append(text)
                self._script_error("program refused: robot is in a stop "
                                   f"(safety mode {self.safety_mode})")
                return
            if self.robot_mode != rtde.ROBOT_MODE_RUNNING:
                self.scripts.append(text)
                self._script_error("program refused: the robot is not running (robot mode "
                                   f"{rtde.ROBOT_MODE_NAMES.get(self.robot_mode)}): power on "
                                   "and release the brakes first")
                return
            self.scripts.append(text)
            if self._refusals:
                self._script_error(f"program refused: {self._refusals.pop(0)}")
                return
            try:
                programs = parse_program(text)
                for name, statements in programs:  # "compile": every function must exist
                    for stmt in statements:
                        if not hasattr(self, f"_do_{call_name(stmt)}"):
                            raise ScriptError(f"program {name}: unknown function "
                                              f"{call_name(stmt)}()")
            except ScriptError as exc:
                self._script_error(str(exc))
                return
            for name, statements in programs:
                prog = Program(name, statements, started_at=self.timestamp)
                prog.moves = any(call_name(s) in ("movej", "movel", "servoj") for s in statements)
                prog.runner = self._run(prog)
                self._program = prog
                self.programs_started += 1
                self.events.append((self.timestamp, "program", name))
                self.runtime_state = rtde.RUNTIME_PLAYING

    def _script_error(self, text: str) -> None:
        log.warning("fake controller: %s", text)
        self.errors.append(text)
        msg = rtde.pack_packet(rtde.TEXT_MESSAGE, rtde.pack_text_message(text[:255], "fake-ur", 2))
        for c in list(self._rtde_conns):
            c.send(msg)

"""The fake controller's shared state, as its servers and interpreter see it.

``FakeURController`` is composed of mixins (the RTDE, script and dashboard servers and the
URScript interpreter) that read and write the controller's state and call one another.
:class:`ControllerState`, their common base, declares that state and those methods for the type
checker: it holds no values and defines nothing at run time; the controller's ``__init__`` sets
every attribute, and the methods are defined in the mixins and the controller.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from pushgrasp.hal.fake.connections import ClientConnection
from pushgrasp.hal.fake.plant import Plant, PlantGripper
from pushgrasp.hal.fake.script import Program
from pushgrasp.hal.real.rtde import FieldValue


class ControllerState:
    """What the fake controller's mixins share (declarations only; see module docstring)."""

    rate: float  # controller ticks per second
    dt: float  # s per tick
    time_scale: float  # controller seconds per wall second
    version: tuple[int, ...]
    plant: Plant
    q_cmd: np.ndarray
    qd_cmd: np.ndarray
    target_q: np.ndarray
    robot_mode: int
    safety_mode: int
    runtime_state: int
    protective_stop_wall: float | None
    unlock_wait: float
    program_files: dict[str, str]
    output_setups: list[tuple[float, tuple[str, ...]]]
    dashboard_log: list[str]
    dashboard_times: list[float]
    popups: list[str]
    analog_out: np.ndarray
    analog_out_voltage: list[bool]
    digital_out: int
    float_registers: np.ndarray
    int_registers: np.ndarray
    bool_registers: int
    input_values: dict[str, FieldValue]
    timestamp: float
    scripts: list[str]
    errors: list[str]
    messages: list[str]
    events: list[tuple[float, str, object]]
    _force_zero: np.ndarray
    _lock: threading.RLock
    _stop: threading.Event
    _rtde_conns: list[ClientConnection]
    _claimed_inputs: dict[str, ClientConnection]
    _refusals: list[str]
    _stall_stream: bool

    if TYPE_CHECKING:
        @property
        def q(self) -> np.ndarray: ...

        @property
        def qd(self) -> np.ndarray: ...

        @property
        def rg2(self) -> PlantGripper: ...

        def _raw_force(self) -> np.ndarray: ...

        def _forget(self, conn: ClientConnection) -> None: ...

        def _halt(self, runtime_state: int) -> None: ...

        def _load_script(self, text: str) -> None: ...

        def _script_error(self, text: str) -> None: ...

        def _run(self, prog: Program) -> Iterator[None]: ...

        def _set_digital(self, bit: int, value: bool) -> None: ...

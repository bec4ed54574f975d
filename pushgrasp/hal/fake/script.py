"""URScript text as the fake controller reads it: programs split into one call per line.

``def name(): ... end`` blocks or single lines, each statement one function call whose arguments
are literals, lists, ``p[...]`` poses, ``pi`` and arithmetic (Python's ``ast`` parses them: the
grammar of these calls is Python's). Anything else is a :class:`ScriptError`, which the controller
reports as a controller reports a script error. :func:`trapezoid` is the velocity profile of
``movej``/``movel``.
"""

from __future__ import annotations

import ast
import gc
import math
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass


class ScriptError(Exception):
    """A URScript program the fake cannot run (parse error, unknown function, bad args)."""


class ScriptPose(list):
    """A ``p[...]`` value."""


def trapezoid(distance: float, v: float, a: float, t: float = 0.0) -> tuple[float, Callable]:
    """Duration and s(tau) in [0, distance] of a trapezoidal (or triangular) profile."""
    if distance <= 1e-12:
        return 0.0, lambda tau: distance
    v, a = max(float(v), 1e-6), max(float(a), 1e-6)
    if t > 0:  # fixed duration: lowest cruise speed that makes it with acceleration a
        disc = (a * t) ** 2 - 4 * a * distance
        v = (a * t - math.sqrt(disc)) / 2 if disc >= 0 else 2 * distance / t
        a = max(a, v * v / max(distance, 1e-12))
    if v * v / a > distance:  # triangular
        v = math.sqrt(distance * a)
    ta = v / a
    duration = distance / v + ta

    def s(tau: float) -> float:
        tau = min(max(tau, 0.0), duration)
        if tau < ta:
            return 0.5 * a * tau * tau
        if tau > duration - ta:
            r = duration - tau
            return distance - 0.5 * a * r * r
        return 0.5 * a * ta * ta + v * (tau - ta)

    return duration, s


ALLOWED_BINOPS = {ast.Add: lambda x, y: x + y, ast.Sub: lambda x, y: x - y,
                   ast.Mult: lambda x, y: x * y, ast.Div: lambda x, y: x / y}


def parse_program(text: str) -> list[tuple[str, list[ast.Call]]]:
    """Split received text into programs ``(name, statements)``; raises :class:`ScriptError`."""
    programs: list[tuple[str, list[ast.Call]]] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        raw = lines[i].split("#", 1)[0].rstrip()
        i += 1
        if not raw.strip():
            continue
        stripped = raw.strip()
        if stripped.startswith("def "):
            header = stripped[4:]
            if not header.endswith(":") or "(" not in header:
                raise ScriptError(f"line {i}: bad program header {stripped!r}")
            name = header.split("(", 1)[0].strip()
            body: list[ast.Call] = []
            while True:
                if i >= len(lines):
                    raise ScriptError(f"program {name!r} has no closing 'end'")
                line = lines[i].split("#", 1)[0].strip()
                i += 1
                if line == "end":
                    break
                if line:
                    body.append(_parse_statement(line, i))
            programs.append((name, body))
        else:
            programs.append(("line", [_parse_statement(stripped, i)]))
    return programs


# CPython 3.11's AST builder checks its recursion depth before and after converting a tree and
# raises SystemError ("AST constructor recursion depth mismatch") when other Python code ran in
# between on the same thread: a garbage collection started there runs finalizers (a MuJoCo
# renderer's __del__, say) in the middle. The fake's threads therefore parse one at a time with
# the collector paused.
_PARSE_LOCK = threading.Lock()


def _ast_parse(line: str) -> ast.expr:
    with _PARSE_LOCK:
        collecting = gc.isenabled()
        gc.disable()
        try:
            return ast.parse(line, mode="eval").body
        finally:
            if collecting:
                gc.enable()


def _parse_statement(line: str, lineno: int) -> ast.Call:
    try:
        node = _ast_parse(line)
    except SyntaxError:
        raise ScriptError(f"line {lineno}: cannot parse {line!r} (the fake runs one function "
                          "call per line)") from None
    if not isinstance(node, ast.Call) or not isinstance(node.func, ast.Name):
        raise ScriptError(f"line {lineno}: expected a function call, got {line!r}")
    return node




def call_name(call: ast.Call) -> str:
    """The function a parsed statement calls (:func:`parse_program` admits plain names only)."""
    if not isinstance(call.func, ast.Name):
        raise ScriptError(f"expected a call of a named function, got {ast.unparse(call)!r}")
    return call.func.id


@dataclass
class Program:
    """A loaded program: its statements and the generator that runs them, one tick a step."""

    name: str
    statements: list[ast.Call]
    runner: Iterator[None] | None = None
    started_at: float = 0.0
    moves: bool = False

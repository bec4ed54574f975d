"""``pushgrasp/PushGrasp-v0``: the workcell as a Gymnasium environment, one episode per run.

An episode is one run of the paper's evaluation protocol (section 3.4.7), as ``pushgrasp-eval``
runs it (``apps.eval.run_episode``):

* **observation**: ``{"color": (H, W, 3) uint8, "height": (H, W) float32 m}``, the heightmaps
  the agent sees (``Workcell.observe``; H = W = 224 for the paper's view; heights in
  ``[0, workspace.z_max]``);
* **action**: ``MultiDiscrete([2, R, H, W])``, primitive (0 push, 1 grasp), rotation index
  (angle ``r * 2 pi / R``, R = ``model.num_rotations``, 36), heightmap row and column;
  :class:`~pushgrasp.envs.wrappers.FlatAction` gives the ``Discrete(2 R H W)`` form;
* **reward**: the paper's (eqs 42-45, ``learning.agent.reward``): 1 for a successful grasp,
  0.5 for a push after which the heightmaps changed (eq. 45), otherwise 0;
* **terminated** when no object is left in the workspace; **truncated** after more than
  ``max_failures`` failed actions in a row (the clearance rule, 10), at ``max_actions``, or on
  a simulator fault (the scene was rebuilt, the run cannot go on): ``learning.metrics.end_of_run``;
* **info**: ``grasp_success``, ``change_detected``, ``objects_left``, ``fault``, and
  ``executed``, ``pushed_out``, ``removed``, ``position``, ``end`` (the run rule that ended
  the episode, else None);
* ``render_mode="rgb_array"``: ``render()`` is the camera's colour image.

**Seeding**: ``reset(seed=s)`` starts the scene of run 0 of ``pushgrasp-eval seed=s``, and
``reset(seed=s, options={"run": k})`` that of its run k: the drop of random blocks, or the
test case's jitter, comes from the generator ``(s, k)``; the simulation is deterministic, so the
same actions give the same episode. ``reset()`` without a seed draws the next scene from the
same generator. The world (and the camera's depth noise, off by default) is seeded once, by
the config's ``seed``.

Keyword arguments: ``scenario`` (an option of the ``scenario`` group: ``train``, ``random26``,
``challenging/00``, ``novel/01``, ``packed/02`` ...; or a test-case file), ``robot`` (a simulated
backend of the ``robot`` group: ``sim``, and ``twin`` where installed), ``n_objects`` (random
scenarios), ``max_actions``, ``max_failures`` (None: no failure-streak rule), ``overrides`` (any
other ``pushgrasp-eval`` config keys, e.g. ``["primitives=landing", "seed=3"]``), ``preset``
(``paper``, the default: the paper's primitives and view, as an environment for other agents
should be; ``recommended``: ``pushgrasp-eval``'s default, whose 12-pixel view margin makes the
heightmaps 248 x 248).

**Vector envs**: ``gymnasium.make_vec(ENV_ID, num_envs=N, vectorization_mode="async")`` forks
its workers; the environment renders nothing until its first ``reset``, so a fresh process forks
them safely. A process that has already rendered with Mesa's software EGL (llvmpipe, the
machines without a GPU) cannot fork a renderer (the child waits for llvmpipe's threads, which a
fork does not copy): there pass ``vector_kwargs={"context": "forkserver"}`` (or ``"spawn"``).

The cell is the one ``pushgrasp-eval`` builds (``apps.build``); a run of the environment and of
the app give the same episode for the same actions. Choices where Gymnasium leaves room: an
action that the cell refuses (a pixel in the view margin, an unreachable target) is a failed
action that moves nothing (``info["executed"] = False``); ``step`` after the end of an episode
is refused.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pushgrasp.workcell import PRIMITIVES, Action, Workcell

if TYPE_CHECKING:
    from pushgrasp.apps.config import EvalAppConfig

ACTION_FIELDS = ("primitive", "rotation", "row", "col")
# robot backends that need a person at the cell: no environment resets itself there
OPERATED_BACKENDS = ("real",)


def compose_eval_config(overrides: Sequence[str]) -> EvalAppConfig:
    """The ``pushgrasp-eval`` config with ``overrides`` (inside a running Hydra app too), typed
    once here, as the app types it (``apps.config.eval_config``)."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    from pushgrasp.apps.config import CONFIG_MODULE, eval_config, register

    register()
    if GlobalHydra.instance().is_initialized():
        return eval_config(compose("eval", overrides=list(overrides)))
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        return eval_config(compose("eval", overrides=list(overrides)))


def scenario_overrides(scenario: str) -> list[str]:
    """The config overrides that choose ``scenario``: a ``scenario`` group option or a file."""
    from pushgrasp.apps.build import available_scenarios

    options = available_scenarios()
    if scenario in options:
        return [f"scenario={scenario}"]
    if os.path.isfile(scenario):
        return ["scenario=file", f"scenario.testcase='{os.path.abspath(scenario)}'"]
    raise ValueError(f"unknown scenario {scenario!r}: neither a scenario ({', '.join(options)}) "
                     f"nor a test-case file")


def preset_override(preset: str) -> str:
    """``preset=<name>``: ``paper`` (the default: the paper's primitives and 224 x 224 view) or
    ``recommended`` (``pushgrasp-eval``'s default: its primitives and view margin)."""
    from pushgrasp.apps.cli import group_options

    presets = group_options("preset")
    if preset not in presets:
        raise ValueError(f"unknown preset {preset!r}: choose one of {', '.join(presets)}")
    return f"preset={preset}"


def robot_override(robot: str) -> str:
    """``robot=<backend>`` for a simulated backend of the ``robot`` group."""
    from pushgrasp.apps.cli import group_options

    backends = [b for b in group_options("robot") if b not in OPERATED_BACKENDS]
    if robot in OPERATED_BACKENDS:
        raise ValueError(f"robot={robot!r} needs an operator to reset the scene, which an "
                         f"environment cannot ask for: use {', '.join(backends)} here, and "
                         f"pushgrasp-train/pushgrasp-eval robot={robot} on the real cell")
    if robot not in backends:
        raise ValueError(f"unknown robot backend {robot!r}: choose one of {', '.join(backends)}")
    return f"robot={robot}"


def _whole(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")
    return int(value)


class PushGraspEnv(gym.Env):
    """The workcell as a Gymnasium environment (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, scenario: str = "train", robot: str = "sim", n_objects: int | None = None,
                 max_actions: int = 100, max_failures: int | None = 10,
                 render_mode: str | None = None, preset: str = "paper",
                 overrides: Sequence[str] = ()) -> None:
        from pushgrasp.apps.build import build_workcell, build_world
        from pushgrasp.apps.config import ScenarioKind

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is not offered; use 'rgb_array' or "
                             f"None")
        self.render_mode = render_mode
        self.max_actions = _whole("max_actions", max_actions, 1)
        self.max_failures = None if max_failures is None else _whole("max_failures",
                                                                     max_failures, 0)
        given = [preset_override(str(preset)), robot_override(str(robot)),
                 *scenario_overrides(str(scenario))]
        if n_objects is not None:
            given.append(f"scenario.n_objects={_whole('n_objects', n_objects, 1)}")
        self.cfg = compose_eval_config([*given, *overrides])
        sc = self.cfg.scenario
        if sc is None:
            raise ValueError(f"scenario {scenario!r} chose no scenario: give a scenario of the "
                             f"scenario group or a test-case file")
        if sc.kind == ScenarioKind.testcase_dir:
            raise ValueError(f"scenario {scenario!r} is a folder of test cases: make one "
                             f"environment per file (scenario=<file>)")
        if n_objects is not None and sc.kind != ScenarioKind.random:
            raise ValueError(f"n_objects={n_objects} applies to random scenarios; scenario "
                             f"{scenario!r} loads a test case, whose objects are given")
        self.scenario = sc
        self._world = build_world(self.cfg.robot, int(self.cfg.seed))
        self._cell: Workcell | None = build_workcell(self.cfg, sc, int(self.cfg.seed),
                                                     world=self._world)
        self._cell.connect()
        self._base_case = list(self._cell.testcase) if self._cell.testcase is not None else None
        self._change_cfg = self.cfg.perception.change
        rows, cols = self._cell.view.shape
        self.n_rotations = int(self.cfg.model.num_rotations)
        self.observation_space = spaces.Dict({
            "color": spaces.Box(0, 255, (rows, cols, 3), np.uint8),
            # heights above workspace.z_max are dropped by the projection (perception.heightmap)
            "height": spaces.Box(0.0, float(self._cell.view.z_max), (rows, cols), np.float32)})
        self.action_space = spaces.MultiDiscrete([len(PRIMITIVES), self.n_rotations, rows, cols])
        self._scene_seeded = False
        self._hm: Any = None
        self._steps: list[Any] = []
        self._n_objects = 0
        self._done = True

    @property
    def workcell(self) -> Any:
        """The ``pushgrasp.workcell.Workcell`` the environment drives (its landing check, view)."""
        return self._cell

    def _open_cell(self) -> Workcell:
        if self._cell is None:
            raise RuntimeError("the environment is closed: make a new one")
        return self._cell

    # -- the Gymnasium API -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        from pushgrasp.apps.eval import start_run

        super().reset(seed=seed)
        options = dict(options or {})
        run = _whole("options['run']", options.pop("run", 0), 0)
        if options:
            raise ValueError(f"reset(options=...) takes only 'run', got {sorted(options)}")
        cell = self._open_cell()
        if seed is not None:
            rng = np.random.default_rng([int(seed), run])  # pushgrasp-eval's run `run`
        elif not self._scene_seeded:
            rng = np.random.default_rng(int(self.np_random.integers(2**63)))
        else:
            rng = cell.rng  # the next scene of the same generator
        self._scene_seeded = True
        start_run(self.cfg, cell, self._base_case, rng)
        left = cell.objects_left()
        self._n_objects = int(left) if left is not None else int(self.scenario.n_objects)
        if self._n_objects < 1:
            raise RuntimeError("the scenario left no object in the workspace after its reset; "
                               "check the test case (at least one object must lie inside)")
        self._steps, self._done = [], False
        self._pushed_out = cell.objects_pushed_out()
        self._hm = cell.observe()
        return self._observation(self._hm), {"objects_left": left, "pushed_out":
                                             self._pushed_out}

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool,
                                         dict[str, Any]]:
        from pushgrasp.learning.agent import reward
        from pushgrasp.learning.config import AblationConfig, AgentConfig
        from pushgrasp.learning.metrics import END_CLEAR, END_LOST, Step, end_of_run
        from pushgrasp.perception.change import change_detected

        if self._done:
            raise RuntimeError("the episode has ended: call reset() before step()")
        act = self.action(action)
        cell, hm = self._open_cell(), self._hm
        out = cell.execute(act, hm)
        hm_next = cell.observe()
        changed = bool(out.grasp_success) or bool(out.executed) and bool(
            change_detected(hm, hm_next, self._change_cfg))
        pushed_out = cell.objects_pushed_out()
        step = Step(act.primitive, bool(out.executed), bool(out.grasp_success), changed,
                    cell.objects_left(), cell.needs_reset(), pushed_out)
        self._steps.append(step)
        failures = self.max_failures if self.max_failures is not None else len(self._steps)
        end = end_of_run(self._steps, self._n_objects, failures)
        terminated = end is not None and end[1] in (END_CLEAR, END_LOST)
        truncated = not terminated and (end is not None or len(self._steps) >= self.max_actions)
        self._done = terminated or truncated
        r = reward(act.primitive, bool(out.executed), bool(out.grasp_success), changed,
                   AgentConfig(), AblationConfig())
        info = {"grasp_success": bool(out.grasp_success), "change_detected": changed,
                "objects_left": step.objects_left, "fault": out.fault,
                "executed": bool(out.executed), "pushed_out": pushed_out,
                "object_lost": self._pushed_out is not None and (pushed_out or 0) >
                self._pushed_out, "removed": int(out.removed),
                "position": [float(v) for v in out.position],
                "end": end[1] if end is not None else ("max_actions" if truncated else None)}
        self._pushed_out, self._hm = pushed_out, hm_next
        return self._observation(hm_next), float(r), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return np.asarray(self._open_cell().camera.read().color)

    def close(self) -> None:
        cell = getattr(self, "_cell", None)
        if cell is not None:
            cell.disconnect()
            self._cell = None
        world = getattr(self, "_world", None)
        if world is not None and hasattr(world, "close"):
            world.close()  # robot=twin: stop the controller's threads and free its ports
        self._world = None

    # -- actions and observations --------------------------------------------------------
    def action(self, action: Any) -> Action:
        """The workcell's :class:`~pushgrasp.workcell.Action` of a ``MultiDiscrete`` action;
        ``ValueError`` naming the field outside its range."""
        a = np.asarray(action)
        if a.shape != (4,) or a.dtype.kind not in "iuf" or np.any(a != np.round(a)):
            raise ValueError(f"an action is 4 whole numbers {list(ACTION_FIELDS)}, got "
                             f"{action!r}")
        space = self.action_space
        if not isinstance(space, spaces.MultiDiscrete):
            raise TypeError(f"the action space must stay MultiDiscrete, got {space}")
        for name, value, n in zip(ACTION_FIELDS, a, space.nvec, strict=True):
            if not 0 <= value < n:
                raise ValueError(f"action {name}={int(value)} is outside its range 0..{n - 1}")
        p, r, row, col = (int(v) for v in a)
        return Action(PRIMITIVES[p], r, row, col, math.nan)

    @staticmethod
    def _observation(hm: Any) -> dict[str, np.ndarray]:
        return {"color": np.ascontiguousarray(hm.color, dtype=np.uint8),
                "height": np.ascontiguousarray(hm.height, dtype=np.float32)}

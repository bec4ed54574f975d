"""The evaluation metrics of the paper's section 3.4.7, computed from an episode log.

An episode log is a sequence of :class:`Step` rows, one per action, each tagged with the run it
belongs to. The metrics of one scenario (a test case evaluated over n runs, VPG's default n = 30):

* **Completion** (the paper's "average percent clearance"): the percentage of runs that clear
  every object from the workspace without failing more than 10 times in a row.
* **Grasp success** (eq. 46): ``N_successful_grasp / N_grasp_attempts * 100 %``. It is computed per
  run and averaged over the runs that attempted at least one grasp (the paper's "average % grasp
  success per clearance"); the pooled ratio over all runs is reported beside it.
* **Action efficiency** (VPG): objects removed / actions taken, per run, averaged over runs. For a
  cleared run this is VPG's ``n_objects / n_actions``; a run that did not clear counts the objects
  it did remove.
* **Grasp-to-push ratio** (the paper's eq. 47, computed as VPG's ``evaluate.py`` does): grasp
  attempts / all actions of a run, in %, averaged over the runs that completed. Why not eq. 47 as
  printed (successful grasps / successful pushes): that ratio exceeds 100 % whenever a policy
  grasps more than it pushes (a greedy policy that clears 10 objects with one push scores
  1000 %), yet every ratio in the paper's Tables 2-4 lies in 77-100 %, and two of them
  (challenging 02, novel 02) read exactly 100 %, what a policy that never pushes scores by
  VPG's definition. VPG's evaluation script,
  whose protocol the paper follows (30 runs, clearance, grasp success per clearance, action
  efficiency), reports "average grasp to push ratio" as ``len(grasp attempts) / len(actions)``
  over the completed runs: at most 100 %, 100 % for a policy that never pushes. The literal
  eq. 47 is kept beside it as ``grasp_per_push_success`` (None where no push succeeded), and the
  same share over every run, completed or not, as ``grasp_to_push_ratio_all_runs``.

The run rules (:func:`end_of_run`), as in VPG and the paper: a run ends when no object is left
inside the workspace, or as soon as more than ``max_failures`` (10) consecutive actions failed, or
on a simulator fault (the scene was rebuilt, so the run cannot go on); the evaluation also stops
a run at ``max_actions``. An action *fails* when it achieved nothing: a grasp that did not hold an
object, a push that caused no detected change (eq. 45), or an action the cell refused to execute.
An object a grasp lifted counts as removed wherever it lands (the workcell takes it out). An
object that a push or a collision moves out of the workspace does not end the run: the run goes
on with the objects still inside (the robot cannot reach the lost one), and a run that lost an
object this way never counts as completed (it ends ``"cleared, objects lost"`` once the rest is
gone), so every lost object costs the whole run's completion, as VPG's count of picked objects
does. Objects a test case parks outside the workspace are not part of the scene and never
end a run.

Choices where the paper is silent: the per-run averaging of grasp success and action efficiency
follows VPG's evaluation; the pooled figures are in the JSON report too.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass

MAX_CONSECUTIVE_FAILURES = 10

END_CLEAR = "clear"
END_FAILURES = "failures"
END_RESET = "reset"
END_LOST = "cleared, objects lost"
END_LOG = "end of log"

# The reset reasons of a workcell (``workcell.RESET_*``) that do not cut a run short: an empty
# workspace, and an object pushed out of it (the run goes on with the objects still inside).
RESET_EMPTY = "empty workspace"
RESET_OUT = "object out of workspace"


@dataclass(frozen=True)
class Step:
    """One action of an evaluation run, as the episode log records it.

    ``objects_left`` is the number of objects in the workspace *after* the action (None where the
    cell cannot count them; then the workspace counts as clear once every object was grasped).
    ``reset`` is the reason the cell needed a reset after the action, else None.
    ``pushed_out`` is the number of objects that a push or a collision moved out of the workspace
    so far (None where the cell cannot tell).
    """

    primitive: str  # "push" | "grasp"
    executed: bool
    grasp_success: bool
    change_detected: bool
    objects_left: int | None = None
    reset: str | None = None
    pushed_out: int | None = None

    def __post_init__(self) -> None:
        if self.primitive not in ("push", "grasp"):
            raise ValueError(f"step primitive must be 'push' or 'grasp', got {self.primitive!r}")

    @classmethod
    def from_row(cls, row: Mapping) -> Step:
        """Build a step from an episode-log row (a dict with at least these field names)."""
        missing = [k for k in ("primitive", "executed", "grasp_success", "change_detected")
                   if k not in row]
        if missing:
            raise ValueError(f"episode log row lacks {missing}: {dict(row)}")
        return cls(str(row["primitive"]), bool(row["executed"]), bool(row["grasp_success"]),
                   bool(row["change_detected"]), row.get("objects_left"), row.get("reset"),
                   row.get("pushed_out"))


def grasp_succeeded(step: Step) -> bool:
    return step.primitive == "grasp" and step.executed and step.grasp_success


def push_succeeded(step: Step) -> bool:
    """A push succeeds when it changed the scene (eqs 43-45)."""
    return step.primitive == "push" and step.executed and step.change_detected


def action_failed(step: Step) -> bool:
    """True if the action achieved nothing: it counts towards the clearance rule's 10 failures."""
    return not (grasp_succeeded(step) or push_succeeded(step))


def end_of_run(steps: Sequence[Step], n_objects: int,
               max_failures: int = MAX_CONSECUTIVE_FAILURES) -> tuple[int, str] | None:
    """Apply the run rules: ``(number of steps in the run, reason)`` or None to go on.

    The run ends after the first step at which the cell needed a reset for a fault (not
    completed), no object is left inside the workspace (completed, ``"clear"``, unless an object
    was pushed out: ``"cleared, objects lost"``), or more than ``max_failures`` consecutive
    actions have failed (not completed). An object pushed out of the workspace does not end it.
    """
    failures = 0
    grasped = 0
    for i, step in enumerate(steps):
        grasped += grasp_succeeded(step)
        failures = failures + 1 if action_failed(step) else 0
        left = step.objects_left if step.objects_left is not None else n_objects - grasped
        if step.reset and step.reset not in (RESET_EMPTY, RESET_OUT):
            return i + 1, END_RESET
        if left <= 0:
            return i + 1, END_LOST if step.pushed_out else END_CLEAR
        if failures > max_failures:
            return i + 1, END_FAILURES
    return None


@dataclass(frozen=True)
class RunResult:
    """Counts of one run, after the clearance rule cut it."""

    n_objects: int
    actions: int
    grasp_attempts: int
    grasp_successes: int
    push_attempts: int
    push_successes: int
    objects_removed: int
    ended_by: str
    pushed_out: int = 0

    @property
    def completed(self) -> bool:
        return self.ended_by == END_CLEAR

    @property
    def grasp_success(self) -> float | None:
        """Eq. 46 for this run, in %; None if it attempted no grasp."""
        if self.grasp_attempts == 0:
            return None
        return 100.0 * self.grasp_successes / self.grasp_attempts

    @property
    def grasp_share(self) -> float | None:
        """Grasp attempts / actions, in % (VPG's per-run "grasp to push ratio"); None if the run
        took no action."""
        if self.actions == 0:
            return None
        return 100.0 * self.grasp_attempts / self.actions

    @property
    def action_efficiency(self) -> float | None:
        """Objects removed per action, in %; None if the run took no action."""
        if self.actions == 0:
            return None
        return 100.0 * self.objects_removed / self.actions

    def as_dict(self) -> dict:
        d = asdict(self)
        d.update(completed=self.completed, grasp_success=self.grasp_success,
                 action_efficiency=self.action_efficiency, grasp_share=self.grasp_share)
        return d


def summarize_run(steps: Sequence[Step], n_objects: int,
                  max_failures: int = MAX_CONSECUTIVE_FAILURES) -> RunResult:
    """Count one run's actions up to where the clearance rule ends it.

    Steps logged after that point are ignored; a log that stops before the rule fires ends
    with ``ended_by = "end of log"`` (not completed).
    """
    if n_objects < 1:
        raise ValueError(f"a run needs at least one object, got n_objects={n_objects}")
    end = end_of_run(steps, n_objects, max_failures)
    n, reason = end if end is not None else (len(steps), END_LOG)
    run = list(steps[:n])
    grasps = [s for s in run if s.primitive == "grasp"]
    pushes = [s for s in run if s.primitive == "push"]
    g_ok = sum(grasp_succeeded(s) for s in run)
    last_left = run[-1].objects_left if run else None
    lost = int(run[-1].pushed_out or 0) if run else 0
    removed = g_ok if last_left is None else min(g_ok, n_objects - last_left - lost)
    return RunResult(n_objects=n_objects, actions=len(run), grasp_attempts=len(grasps),
                     grasp_successes=g_ok, push_attempts=len(pushes),
                     push_successes=sum(push_succeeded(s) for s in run),
                     objects_removed=max(removed, 0), ended_by=reason, pushed_out=lost)


@dataclass(frozen=True)
class ScenarioMetrics:
    """The four metrics of one scenario (all in %), plus the pooled counts they come from."""

    runs: int
    completion: float
    grasp_success: float | None
    action_efficiency: float | None
    grasp_to_push_ratio: float | None
    grasp_success_pooled: float | None
    grasp_to_push_ratio_all_runs: float | None
    grasp_per_push_success: float | None
    grasp_attempts: int
    grasp_successes: int
    push_attempts: int
    push_successes: int
    actions: int
    # Wilson's 95 % score interval of the completion (%), over the runs as Bernoulli trials
    completion_low: float | None = None
    completion_high: float | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def _mean(values: Iterable[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return sum(vals) / len(vals) if vals else None


def grasp_to_push_ratio(runs: Sequence[RunResult]) -> float | None:
    """The paper's grasp-to-push ratio as VPG computes it (see the module doc): grasp attempts /
    actions in %, per completed run, averaged; None where no run completed."""
    return _mean(r.grasp_share for r in runs if r.completed)


def grasp_per_push_success(grasp_successes: int, push_successes: int) -> float | None:
    """Eq. 47 as printed, successful grasps / successful pushes in % (can exceed 100 %); None
    where no push succeeded."""
    if push_successes == 0:
        return None
    return 100.0 * grasp_successes / push_successes


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson's score interval (in %) for a share of ``successes`` in ``n`` trials, 95 % by
    default: how far a completion measured over n runs can be from the policy's true rate
    (30 runs at 86.7 %: 70.3-94.7 %). Unlike the normal approximation it stays inside 0-100 %
    and is not empty at 0 or n successes."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"a share needs 0 <= successes <= n and n >= 1, got {successes} of {n}")
    p, z2 = successes / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return 100.0 * max(0.0, centre - half), 100.0 * min(1.0, centre + half)


def scenario_metrics(runs: Sequence[RunResult]) -> ScenarioMetrics:
    """Completion, grasp success (eq. 46), action efficiency and grasp-to-push ratio (eq. 47)."""
    if not runs:
        raise ValueError("scenario_metrics needs at least one run")
    g_att = sum(r.grasp_attempts for r in runs)
    g_ok = sum(r.grasp_successes for r in runs)
    p_ok = sum(r.push_successes for r in runs)
    actions = sum(r.actions for r in runs)
    completed = sum(r.completed for r in runs)
    low, high = wilson_interval(completed, len(runs))
    return ScenarioMetrics(
        runs=len(runs),
        completion=100.0 * completed / len(runs),
        grasp_success=_mean(r.grasp_success for r in runs),
        action_efficiency=_mean(r.action_efficiency for r in runs),
        grasp_to_push_ratio=grasp_to_push_ratio(runs),
        grasp_success_pooled=100.0 * g_ok / g_att if g_att else None,
        grasp_to_push_ratio_all_runs=100.0 * g_att / actions if actions else None,
        grasp_per_push_success=grasp_per_push_success(g_ok, p_ok),
        grasp_attempts=g_att,
        grasp_successes=g_ok,
        push_attempts=sum(r.push_attempts for r in runs),
        push_successes=p_ok,
        actions=actions,
        completion_low=low,
        completion_high=high,
    )


def metrics_from_log(rows: Iterable[Mapping], max_failures: int = MAX_CONSECUTIVE_FAILURES
                     ) -> dict[str, ScenarioMetrics]:
    """Metrics per scenario from episode-log rows with ``scenario``, ``run``, ``n_objects``."""
    grouped: dict[str, dict[int, list[Mapping]]] = {}
    for row in rows:
        grouped.setdefault(str(row["scenario"]), {}).setdefault(int(row["run"]), []).append(row)
    out: dict[str, ScenarioMetrics] = {}
    for scenario, by_run in grouped.items():
        results = []
        for run_rows in by_run.values():
            run_rows = sorted(run_rows, key=lambda r: int(r["step"]))
            results.append(summarize_run([Step.from_row(r) for r in run_rows],
                                         int(run_rows[0]["n_objects"]), max_failures))
        out[scenario] = scenario_metrics(results)
    return out


# ----------------------------------------------------------------------------------------------
# Training curves (Figs 14-15)
# ----------------------------------------------------------------------------------------------


def moving_success_rate(successes: Sequence[bool], window: int) -> list[float]:
    """Rate of True over the last ``window`` entries at each index (shorter at the start)."""
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    out, total = [], 0
    for i, s in enumerate(successes):
        total += bool(s)
        if i >= window:
            total -= bool(successes[i - window])
        out.append(total / min(i + 1, window))
    return out


def push_then_grasp_flags(primitives: Sequence[str], grasp_success: Sequence[bool],
                          push_success: Sequence[bool]) -> list[tuple[int, bool]]:
    """Grasps that directly follow a successful push: ``(index, grasp succeeded)`` pairs.

    The dotted "push then grasp success" curves of Figs 14-15 are the moving success rate over
    these grasps.
    """
    out = []
    for i in range(1, len(primitives)):
        if primitives[i] == "grasp" and primitives[i - 1] == "push" and push_success[i - 1]:
            out.append((i, bool(grasp_success[i])))
    return out

"""Evaluate the shipped policy through the Gymnasium environment ``pushgrasp/PushGrasp-v0``.

    python examples/eval_shipped_policy_gym.py --scenario challenging/00 --runs 3
    python examples/eval_shipped_policy_gym.py --scenario random26 --runs 5 --frozen

The policy acts on the environment's observations alone (the heightmaps) and steps it with
``MultiDiscrete`` actions; run k is ``env.reset(seed=seed, options={"run": k})``, the scene of
``pushgrasp-eval``'s run k. As ``pushgrasp-eval`` does by default (``learn_online=true``, VPG's
test protocol), the policy learns from each action of a run through its agent
(``OnlineLearningPolicy.learn``, on the transition the environment returned) and starts every run
from the trained weights; ``--frozen`` evaluates it frozen (``learn_online=false``). Either way
the actions and outcomes are those of ``pushgrasp-eval`` with the same seed and settings.

Prints the metrics of section 3.4.7 (``learning.metrics``) over the runs.
"""

from __future__ import annotations

import argparse
import types
from collections.abc import Sequence

import gymnasium as gym

import pushgrasp.envs  # noqa: F401  (registers pushgrasp/PushGrasp-v0)
from pushgrasp.apps.eval import merged_model_config, with_shipped_policy
from pushgrasp.apps.policy import greedy_policy
from pushgrasp.learning.metrics import Step, scenario_metrics, summarize_run
from pushgrasp.learning.selection import selection_rules
from pushgrasp.workcell import PRIMITIVES, view_geometry


def evaluate(scenario: str = "challenging/00", runs: int = 3, seed: int = 0,
             max_actions: int = 100, learn_online: bool = True, checkpoint: str | None = None,
             overrides: Sequence[str] = ()) -> list[list[dict]]:
    """The actions and outcomes of ``runs`` runs of the policy (default: the shipped one) on
    ``scenario``, one list of rows per run."""
    given = [f"seed={seed}", f"learn_online={str(learn_online).lower()}", *overrides]
    if checkpoint:
        given.append(f"checkpoint={checkpoint}")
    env = gym.make("pushgrasp/PushGrasp-v0", scenario=scenario, max_actions=max_actions,
                   overrides=given)
    try:
        cell = env.unwrapped.workcell
        policy = greedy_policy(merged_model_config(with_shipped_policy(env.unwrapped.cfg)))
        policy.agent.set_view(*view_geometry(cell))  # the heightmaps' extent
        agent = policy.agent  # its selection rules, built by the one factory as eval builds them
        agent.set_rules(selection_rules(agent.cfg, agent.model_cfg.num_rotations, cell))
        return [_run(env, policy, seed, k) for k in range(runs)]
    finally:
        env.close()


def _heightmaps(obs: dict) -> types.SimpleNamespace:
    return types.SimpleNamespace(color=obs["color"], height=obs["height"])


def _run(env: gym.Env, policy, seed: int, run: int) -> list[dict]:
    policy.reset()  # the trained weights, no memory of the last run
    obs, start = env.reset(seed=seed, options={"run": run})
    hm, rows = _heightmaps(obs), []
    while True:
        a = policy(hm).action
        obs, reward, terminated, truncated, info = env.step(
            [PRIMITIVES.index(a.primitive), a.rotation, a.row, a.col])
        rows.append({"n_objects": start["objects_left"], "primitive": a.primitive,
                     "rotation": int(a.rotation), "row": int(a.row), "col": int(a.col),
                     "q_value": float(a.q_value), "reward": reward,
                     **{k: info[k] for k in ("executed", "grasp_success", "change_detected",
                                             "objects_left", "pushed_out", "removed", "fault",
                                             "position")}})
        if terminated or truncated:
            return rows
        hm_next = _heightmaps(obs)
        policy.note_outcome(a, info["executed"], info["grasp_success"], info["change_detected"])
        learn = getattr(policy, "learn", None)
        if learn is not None:  # learn_online: one step on this transition, the run goes on
            learn(hm, a, info["executed"], info["grasp_success"], info["change_detected"],
                  hm_next, object_lost=info["object_lost"])
        hm = hm_next


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="challenging/00")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-actions", type=int, default=100)
    parser.add_argument("--checkpoint", default=None, help="default: the shipped policy")
    parser.add_argument("--frozen", action="store_true", help="learn_online=false")
    args = parser.parse_args()
    episodes = evaluate(args.scenario, args.runs, args.seed, args.max_actions,
                        not args.frozen, args.checkpoint)
    results = []
    for k, rows in enumerate(episodes):
        res = summarize_run([Step.from_row(r) for r in rows], int(rows[0]["n_objects"]))
        results.append(res)
        print(f"run {k}: {res.actions} actions, ended by {res.ended_by}, "
              f"{res.grasp_successes}/{res.grasp_attempts} grasps")
    m = scenario_metrics(results)
    print(f"{args.scenario}: completion {m.completion:.1f} %, grasp success "
          f"{m.grasp_success if m.grasp_success is None else round(m.grasp_success, 1)} %")


if __name__ == "__main__":
    main()

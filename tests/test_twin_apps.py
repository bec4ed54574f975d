"""``pushgrasp-train robot=twin`` and ``pushgrasp-eval robot=twin``, in process, on a fast twin
(``time_scale=4``, the operator's confirmation by flag), with a fault injected mid-action: every
iteration has one log row and one replay transition, and the loop goes on; resume continues."""

from __future__ import annotations

import json

import pytest
from hydra import compose, initialize_config_module

from pushgrasp.apps import build
from pushgrasp.apps import eval as eval_app
from pushgrasp.apps.config import CONFIG_MODULE, register
from pushgrasp.apps.eval import run_eval
from pushgrasp.apps.train import run_train
from pushgrasp.learning.checkpoint import load_checkpoint

pytestmark = pytest.mark.usefixtures("no_leaked_threads")

TWIN = ["robot=twin", "robot.time_scale=4", "robot.confirm_unlock=true"]


@pytest.fixture
def hydra_ctx():
    register()
    with initialize_config_module(config_module=CONFIG_MODULE, version_base=None):
        yield


@pytest.fixture(autouse=True)
def close_the_twins(no_leaked_threads, monkeypatch):
    """The apps disconnect their devices; the twins they built are closed here (an app's
    process closes them at exit)."""
    built = []

    def build_world(cfg, seed):
        built.append(real_build_world(cfg, seed))
        return built[-1]

    real_build_world = build.build_world
    monkeypatch.setattr(build, "build_world", build_world)
    monkeypatch.setattr(eval_app, "build_world", build_world)
    yield
    for world in built:
        world.close()


@pytest.fixture
def drop_at(monkeypatch):
    """``drop_at(k)``: the RTDE connection drops 0.3 s into the k-th action of every workcell
    built from now on (counting from 0); the faults fired are listed in the returned list."""
    fired: list[int] = []

    def arm(k: int) -> list[int]:
        def hook(cell) -> None:
            count = [0]

            def listener(action, outcome) -> None:
                if outcome is None:
                    if count[0] == k:
                        cell.scene.controller.fault_during_motion("drop", after=0.3)
                        fired.append(k)
                    count[0] += 1

            cell.action_listeners.append(listener)

        monkeypatch.setattr(build, "WORKCELL_HOOKS", [hook])
        return fired

    return arm


def _rows(path) -> list[dict]:
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def test_train_on_the_twin_with_a_dropped_connection_then_resume(hydra_ctx, tmp_path, drop_at):
    fired = drop_at(1)
    run = str(tmp_path / "run")
    cfg = compose("train", overrides=[*TWIN, "model=light", "iterations=3", "seed=0",
                                      f"run_dir={run}", "progress=false", "trainer.n_objects=2",
                                      "plot_every=0"])
    run_train(cfg)
    rows = _rows(f"{run}/log.jsonl")
    assert fired == [1]
    assert [r["iteration"] for r in rows] == [0, 1, 2]
    assert rows[1]["fault"] and "connection" in rows[1]["fault"]  # and the loop went on
    assert load_checkpoint(f"{run}/checkpoint.pt")["replay"]["added"] == 3
    again = ["resume=true", f"run_dir={run}", "iterations=5", "progress=false"]
    run_train(compose("train", overrides=again), overrides=again)
    rows = _rows(f"{run}/log.jsonl")
    assert [r["iteration"] for r in rows] == [0, 1, 2, 3, 4]
    assert load_checkpoint(f"{run}/checkpoint.pt")["replay"]["added"] == 5


def test_eval_on_the_twin_runs_a_test_case_through_a_fault(hydra_ctx, tmp_path, drop_at):
    fired = drop_at(0)
    out = str(tmp_path / "eval")
    cfg = compose("eval", overrides=[*TWIN, "scenarios=[challenging/00]", "runs=2", "seed=0",
                                     "max_actions=3", f"output_dir={out}", "progress=false",
                                     "qmap_pngs=0", "learn_online=false"])
    run_eval(cfg, out)
    rows = _rows(f"{out}/episodes.jsonl")
    assert fired == [0]
    runs = sorted({r["run"] for r in rows})
    assert runs == [0, 1]  # the evaluation went on after the faulted run
    for run in runs:
        steps = [r["step"] for r in rows if r["run"] == run]
        assert steps == list(range(len(steps)))
    first = [r for r in rows if r["run"] == 0]
    assert len(first) == 1 and "connection" in first[0]["fault"]
    assert first[0]["reset"] == "fault"


def test_an_unknown_test_case_on_the_twin_is_one_line(hydra_ctx, tmp_path):
    cfg = compose("eval", overrides=[*TWIN, "scenarios=[challenging/99]", "runs=1",
                                     f"output_dir={tmp_path}", "progress=false"])
    with pytest.raises(ValueError, match="challenging/99") as info:
        run_eval(cfg, str(tmp_path))
    assert "\n" not in str(info.value)


def test_the_contact_stop_has_one_name_on_the_twin_as_on_every_backend(hydra_ctx):
    """``robot.contact_stop_force`` is the guarded stop on sim, real and twin alike (the twin
    hands it to its real adapters); the adapters' inner spelling is refused, naming the key."""
    from pushgrasp.apps.config import eval_config

    for backend in ("sim", "real", "twin"):
        cfg = eval_config(compose("eval", overrides=[f"robot={backend}",
                                                     "robot.contact_stop_force=20"]))
        assert cfg.robot.contact_stop_force == 20.0
    twin = eval_config(compose("eval", overrides=["robot=twin", "robot.contact_stop_force=20"]))
    assert twin.robot.real.contact_stop_force == 20.0  # what the real adapters stop at
    for inner in ("real", "sim"):
        with pytest.raises(ValueError, match=r"set robot\.contact_stop_force") as info:
            eval_config(compose("eval", overrides=["robot=twin",
                                                   f"robot.{inner}.contact_stop_force=20"]))
        assert f"robot.{inner}.contact_stop_force" in str(info.value)

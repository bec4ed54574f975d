"""``pushgrasp/PushGrasp-v0``: Gymnasium's own checker, vector envs, seeding, the flat action,
and the one-line errors of bad input.

Small scenes (3 random blocks, or challenging/00) and a few actions each."""

import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="Gymnasium is not installed: pip install "
                          "'pushgrasp[gym]' to test pushgrasp.envs")

from pushgrasp.envs import ENV_ID, FlatAction, PushGraspEnv  # noqa: E402

SMALL = {"scenario": "train", "n_objects": 3, "max_actions": 3}


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID, **SMALL)
    yield e
    e.close()


def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    e = gym.make(ENV_ID, **SMALL, render_mode="rgb_array").unwrapped  # with its spec
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a checker's warning is a failure too
            check_env(e, skip_render_check=False)
        frame = e.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    finally:
        e.close()


def test_spaces_follow_the_configuration(env):
    space = env.observation_space
    assert space["color"].shape == (224, 224, 3) and space["color"].dtype == np.uint8
    assert space["height"].shape == (224, 224) and space["height"].dtype == np.float32
    assert list(env.action_space.nvec) == [2, 36, 224, 224]  # model.num_rotations = 36
    with_margin = PushGraspEnv(**SMALL, overrides=["workcell.view_margin_pixels=4"])
    try:
        assert list(with_margin.action_space.nvec) == [2, 36, 232, 232]
    finally:
        with_margin.close()


def test_reset_seed_reproduces_the_scene_and_the_episode(env):
    actions = [[1, 0, 112, 112], [0, 9, 100, 120], [1, 18, 90, 130]]

    def episode(seed):
        obs, info = env.reset(seed=seed)
        out = [(obs, info)]
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            out.append((obs, reward, terminated, truncated, info))
            if terminated or truncated:
                break
        return out

    first, again, other = episode(5), episode(5), episode(6)
    assert len(first) == len(again)
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a[0]["color"], b[0]["color"])
        assert np.array_equal(a[0]["height"], b[0]["height"])
        assert a[1:] == b[1:]
    assert not np.array_equal(first[0][0]["height"], other[0][0]["height"])  # another drop
    assert first[-1][3] and first[-1][4]["end"] == "max_actions"  # truncated at max_actions=3


def test_episode_ends_as_the_clearance_rule_says(env):
    """max_failures=0: the first failed action ends the episode, truncated; an action refused
    outside the workspace is such a failure, with reward 0."""
    e = PushGraspEnv(scenario="train", n_objects=3, max_actions=5, max_failures=0,
                     overrides=["workcell.view_margin_pixels=4"])
    try:
        e.reset(seed=0)
        obs, reward, terminated, truncated, info = e.step([1, 0, 0, 0])  # in the view margin
        assert not info["executed"] and reward == 0.0
        assert truncated and not terminated and info["end"] == "failures"
        with pytest.raises(RuntimeError, match=r"call reset\(\)"):
            e.step([1, 0, 112, 112])
    finally:
        e.close()


VECTOR_SCRIPT = """
import hashlib, json, numpy as np, gymnasium as gym
import pushgrasp.envs
vec = gym.make_vec("pushgrasp/PushGrasp-v0", num_envs=2, vectorization_mode="async",
                   scenario="train", n_objects=3, max_actions=3)
obs, info = vec.reset(seed=10)
out = {"shapes": [list(obs["color"].shape), list(obs["height"].shape)],
       "heights": [hashlib.sha256(h.tobytes()).hexdigest() for h in obs["height"]]}
obs, reward, terminated, truncated, info = vec.step(np.array([[1, 0, 112, 112],
                                                             [0, 0, 112, 112]]))
out.update(reward=reward.tolist(), objects_left=info["objects_left"].tolist(),
           truncated=truncated.tolist())
vec.close()
print("RESULT " + json.dumps(out))
"""


def test_make_vec_async_steps_two_envs(env):
    """Gymnasium's async vector env, with its default (fork) context, in a fresh interpreter as a
    user's script is: its workers fork from a process that has not rendered (a process that
    rendered with Mesa's software EGL cannot fork renderers, see ``envs.workcell_env``)."""
    import hashlib
    import json
    import os
    import signal
    import subprocess

    proc = subprocess.Popen([sys.executable, "-c", VECTOR_SCRIPT], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    assert proc.returncode == 0, stderr[-2000:]
    out = json.loads(stdout.split("RESULT ", 1)[1])
    assert out["shapes"] == [[2, 224, 224, 3], [2, 224, 224]]
    for i in range(2):  # env i was reset with seed 10 + i: the single env's scene
        single, _ = env.reset(seed=10 + i)
        assert out["heights"][i] == hashlib.sha256(single["height"].tobytes()).hexdigest()
    assert set(out["reward"]) <= {0.0, 0.5, 1.0} and out["truncated"] == [False, False]
    assert all(0 < n <= 3 for n in out["objects_left"])


def test_flat_action_is_the_q_map_order(env):
    flat = FlatAction(env)
    assert flat.action_space.n == 2 * 36 * 224 * 224
    index = ((1 * 36 + 2) * 224 + 3) * 224 + 4
    assert list(flat.action(index)) == [1, 2, 3, 4] and flat.flat([1, 2, 3, 4]) == index
    with pytest.raises(ValueError, match=r"0\.\.3612671"):
        flat.action(2 * 36 * 224 * 224)
    flat.reset(seed=0)
    _, _, _, _, info = flat.step(flat.flat([1, 0, 112, 112]))
    assert info["position"][0] == pytest.approx(env.unwrapped.workcell.view.pixel_to_xy(
        112, 112)[0])


def test_bad_input_gets_one_line(env):
    with pytest.raises(ValueError, match=r"unknown scenario 'nowhere'.*random26"):
        gym.make(ENV_ID, scenario="nowhere")
    with pytest.raises(ValueError, match=r"unknown preset 'best': choose one of .*paper"):
        gym.make(ENV_ID, preset="best")
    with pytest.raises(ValueError, match=r"unknown robot backend 'ufo': choose one of .*sim"):
        gym.make(ENV_ID, robot="ufo")
    with pytest.raises(ValueError, match=r"robot='real' needs an operator"):
        gym.make(ENV_ID, robot="real")
    with pytest.raises(ValueError, match=r"n_objects=3 applies to random scenarios"):
        gym.make(ENV_ID, scenario="challenging/00", n_objects=3)
    with pytest.raises(ValueError, match="max_actions must be a whole number >= 1"):
        gym.make(ENV_ID, max_actions=0)
    env.reset(seed=0)
    for action, field, top in (([2, 0, 0, 0], "primitive", 1), ([0, 36, 0, 0], "rotation", 35),
                               ([0, 0, 224, 0], "row", 223), ([0, 0, 0, -1], "col", 223)):
        with pytest.raises(ValueError, match=rf"action {field}=-?\d+ is outside its range "
                                             rf"0\.\.{top}$"):
            env.step(action)
    with pytest.raises(ValueError, match=r"an action is 4 whole numbers"):
        env.step([0, 0, 1.5, 0])


def test_without_gymnasium_the_import_says_how_to_install(monkeypatch):
    for name in [m for m in sys.modules if m == "pushgrasp.envs" or
                 m.startswith("pushgrasp.envs.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "gymnasium", None)
    with pytest.raises(ImportError, match=r"^pushgrasp.envs needs Gymnasium .* "
                                          r"pip install 'pushgrasp\[gym\]'$"):
        import pushgrasp.envs  # noqa: F401


def test_the_twin_backend_steps_through_the_real_adapters():
    """``robot="twin"``: the same environment over the real RTDE/URScript/RealSense adapters
    against the MuJoCo cell; a grasp at the highest pixel runs and reports its outcome."""
    pytest.importorskip("pyrealsense2")
    twin = gym.make(ENV_ID, scenario="challenging/00", robot="twin",
                    overrides=["robot.time_scale=4", "robot.confirm_unlock=true"])
    try:
        obs, info = twin.reset(seed=0)
        assert obs["height"].shape == (224, 224) and obs["height"].max() > 0.02
        r, c = np.unravel_index(np.argmax(obs["height"]), obs["height"].shape)
        obs, reward, terminated, truncated, info = twin.step(np.array([1, 0, r, c]))
        assert reward == (1.0 if info["grasp_success"] else 0.0)
        assert {"grasp_success", "change_detected", "objects_left", "fault"} <= set(info)
        assert twin.observation_space.contains(obs)
    finally:
        twin.close()

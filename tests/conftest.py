"""Setup shared by every test module."""

import gc
import threading
import time

import pytest


@pytest.fixture
def no_leaked_threads():
    """Fail a test that leaves a thread running 3 s after it ended (sockets, receivers).

    It first collects the garbage of earlier tests on the main thread, where MuJoCo's EGL
    contexts are current: a ``SimWorld`` renderer left unreferenced by a simulation test would
    otherwise be finalised by whichever thread next triggers a collection, e.g. a fake
    controller's socket thread, where ``eglMakeCurrent`` fails with EGL_BAD_ACCESS.
    """
    gc.collect()
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        extra = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not extra:
            return
        time.sleep(0.02)
    raise AssertionError(f"threads left running: {[t.name for t in extra]}")


@pytest.fixture(scope="session")
def ray_local():
    """A local Ray of two CPUs for the distributed tests (started once, shut down after); the
    tests that use it skip where Ray is not installed."""
    ray = pytest.importorskip("ray", reason="Ray is not installed: pip install "
                              "'pushgrasp[distributed]' to run the distributed tests")
    from pushgrasp.distributed.cluster import start_local

    start_local(num_cpus=2)
    yield ray
    ray.shutdown()


def pytest_sessionstart():
    """Stop at once, with the one command to run, where MuJoCo's headless renderer (EGL, the
    default ``MUJOCO_GL``) has no EGL library: every simulation test would fail otherwise."""
    import ctypes.util
    import os

    if os.environ.get("MUJOCO_GL", "egl") == "egl" and ctypes.util.find_library("EGL") is None:
        pytest.exit("MuJoCo renders headless through EGL and libEGL.so.1 is missing: install it "
                    "with `sudo apt-get install -y libegl1 libgl1` (make test does it as root)",
                    returncode=1)


@pytest.fixture
def eval_episodes():
    """``(cfg, out_dir) -> (paths, rows)``: ``pushgrasp-eval`` run in this process at one torch
    thread, as each Ray worker of ``workers=N`` runs (on AVX2-only CPUs fp32 convolutions round
    differently with another thread count), and its episode rows without their wall times: the
    oracle the distributed evaluations are compared with."""
    import json

    import torch

    from pushgrasp.apps.eval import run_eval

    def run(cfg, out_dir):
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            paths = run_eval(cfg, str(out_dir))
        finally:
            torch.set_num_threads(threads)
        rows = [json.loads(line) for line in open(paths["episodes"])]
        for r in rows:
            r.pop("seconds")
        return paths, rows

    return run

"""Test-session setup shared by every test module."""

import gc
import threading
import time

import pytest


@pytest.fixture(autouse=True)
def _collect_garbage_on_the_main_thread():
    """Collect each test's garbage on the main thread, where MuJoCo's EGL contexts are current.

    A test that leaves a ``SimWorld`` (and its renderer) unreferenced would otherwise have the
    renderer finalised by whichever thread next triggers a collection, e.g. a fake controller's
    socket thread, where ``eglMakeCurrent`` fails with EGL_BAD_ACCESS.
    """
    yield
    gc.collect()


@pytest.fixture
def no_leaked_threads():
    """Fail a test that leaves a thread running 3 s after it ended (sockets, receivers)."""
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        extra = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not extra:
            return
        time.sleep(0.02)
    raise AssertionError(f"threads left running: {[t.name for t in extra]}")

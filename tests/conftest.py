"""Test-session setup shared by every test module."""

import gc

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

"""Test-session setup shared by every test module.

Load triton's native library before any MuJoCo EGL context exists. Triton (pulled in by torch
the first time an optimiser is built, through ``torch._dynamo``) carries its own LLVM; once
Mesa's EGL renderer has loaded the system LLVM, importing triton crashes the process with a
segmentation fault (reproduced: render a ``SimWorld`` frame, then ``import triton``). Loading it
first is harmless, and it keeps the suite independent of test order.
"""

import gc

import pytest

try:
    import triton  # noqa: F401
except ImportError:  # torch without triton (e.g. some CPU wheels): nothing to preload
    pass


@pytest.fixture(autouse=True)
def _collect_garbage_on_the_main_thread():
    """Collect each test's garbage on the main thread, where MuJoCo's EGL contexts are current.

    A test that leaves a ``SimWorld`` (and its renderer) unreferenced would otherwise have the
    renderer finalised by whichever thread next triggers a collection, e.g. a fake controller's
    socket thread, where ``eglMakeCurrent`` fails with EGL_BAD_ACCESS.
    """
    yield
    gc.collect()

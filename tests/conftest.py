"""Test-session setup shared by every test module.

Load triton's native library before any MuJoCo EGL context exists. Triton (pulled in by torch
the first time an optimiser is built, through ``torch._dynamo``) carries its own LLVM; once
Mesa's EGL renderer has loaded the system LLVM, importing triton crashes the process with a
segmentation fault (reproduced: render a ``SimWorld`` frame, then ``import triton``). Loading it
first is harmless, and it keeps the suite independent of test order.
"""

try:
    import triton  # noqa: F401
except ImportError:  # torch without triton (e.g. some CPU wheels): nothing to preload
    pass

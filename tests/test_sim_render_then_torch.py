"""Rendering a simulated frame and then training a network works in one process, in that order.

Torch's first optimiser imports triton, whose LLVM crashes the process if Mesa's EGL renderer
loaded first; the simulated camera preloads triton before its first EGL context. A fresh
interpreter is needed, since the pytest process may have imported triton already.
"""

import subprocess
import sys

SCRIPT = """
from pushgrasp.hal.sim import SimConfig, SimWorld
frame = SimWorld(SimConfig(), seed=0).camera.read()
import torch
net = torch.nn.Linear(2, 1)
opt = torch.optim.SGD(net.parameters(), lr=0.1)
net(torch.ones(1, 2)).sum().backward()
opt.step()
print("ok", frame.depth.shape)
"""


def test_render_then_build_an_optimiser_in_one_process():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "ok (480, 640)" in out.stdout

"""The twin's rooms keep their boundaries: the fake controller and the real adapters never reach
the simulation; only ``hal.twin`` joins ``hal.fake`` and ``hal.sim``."""

from __future__ import annotations

import pytest
from test_import_graph import GRAPH, _reaches


@pytest.mark.parametrize("package", ["pushgrasp.hal.real", "pushgrasp.hal.fake"])
def test_real_and_fake_never_reach_the_simulation(package):
    modules = [m for m in GRAPH if m == package or m.startswith(package + ".")]
    assert modules, f"no modules under {package}"
    offenders = sorted(f"{m} -> {t}" for m in modules for t in _reaches(m, GRAPH)
                       if t.startswith("pushgrasp.hal.sim"))
    assert offenders == []


def test_the_fake_controller_stays_importable_where_it_was():
    from pushgrasp.hal.fake import FakeURController
    from pushgrasp.hal.real import fake_controller

    assert fake_controller.FakeURController is FakeURController

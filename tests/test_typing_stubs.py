"""The stubs in typings/ (what pyright reads for mujoco and pinocchio) name what the installed
packages have: every declared function, class and enum member exists, with the same values."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

TYPINGS = Path(__file__).resolve().parents[1] / "typings"


def _declared(package: str) -> dict[str, ast.stmt]:
    tree = ast.parse((TYPINGS / package / "__init__.pyi").read_text())
    return {node.name: node for node in tree.body
            if isinstance(node, ast.FunctionDef | ast.ClassDef) and not node.name.startswith("_")}


@pytest.mark.parametrize("package", ["mujoco", "pinocchio"])
def test_every_declared_name_exists_in_the_installed_package(package):
    module = importlib.import_module(package)
    declared = _declared(package)
    assert declared, f"typings/{package} declares nothing"
    missing = sorted(name for name in declared if not hasattr(module, name))
    assert not missing, f"typings/{package} declares names the package lacks: {missing}"


def test_mujoco_enum_members_and_values_match_the_bindings():
    import mujoco

    enums = {name: node for name, node in _declared("mujoco").items()
             if isinstance(node, ast.ClassDef) and any(
                 isinstance(b, ast.Name) and b.id == "IntEnum" for b in node.bases)}
    assert "mjtGeom" in enums
    for name, node in enums.items():
        stub = {t.targets[0].id: ast.literal_eval(t.value) for t in node.body
                if isinstance(t, ast.Assign) and isinstance(t.targets[0], ast.Name)}
        real = {k: int(v) for k, v in getattr(mujoco, name).__members__.items()}
        assert stub == real, f"typings/mujoco {name} differs from mujoco {mujoco.__version__}"

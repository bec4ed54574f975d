"""pushgrasp-export's provenance of a run directory."""

from __future__ import annotations

import pytest

from pushgrasp.apps import export
from pushgrasp.apps.export import run_provenance


def test_provenance_reads_the_seed_and_refuses_a_config_that_is_not_a_mapping(tmp_path, capsys):
    (tmp_path / "config.yaml").write_text("seed: 7\nmodel:\n  name: light\n")
    prov = run_provenance(str(tmp_path))
    assert prov["seed"] == 7 and prov["model"] == "light"
    (tmp_path / "config.yaml").write_text("- seed: 7\n")
    with pytest.raises(ValueError, match="config.yaml must hold a mapping"):
        run_provenance(str(tmp_path))
    (tmp_path / "checkpoint.pt").write_bytes(b"")
    assert export.main([str(tmp_path), str(tmp_path / "p.pt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pushgrasp-export: ") and "mapping" in err[0]

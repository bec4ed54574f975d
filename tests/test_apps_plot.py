"""pushgrasp-plot reads training logs (JSONL / CSV / run dirs / multirun dirs) and plots them."""

import csv
import gzip
import json

import cv2
import pytest

from pushgrasp.apps.plot import (
    LogError,
    curves,
    find_logs,
    main,
    read_log,
    run_label,
    summarize,
    summary_tables,
)


def _rows(n, p_grasp_ok):
    rows = []
    for i in range(n):
        prim = "push" if i % 3 == 0 else "grasp"
        rows.append({"iteration": i, "primitive": prim,
                     "grasp_success": prim == "grasp" and (i % 10) < 10 * p_grasp_ok,
                     "change_detected": prim == "push" or (i % 10) < 10 * p_grasp_ok})
    return rows


def _write_jsonl(path, rows, torn=False):
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(json.dumps(r) + "\n" for r in rows)
    path.write_text(text + ('{"iteration": 9' if torn else ""))


def test_curves_hand_computed():
    rows = [{"primitive": p, "grasp_success": g, "change_detected": c} for p, g, c in [
        ("grasp", True, True), ("push", False, True), ("grasp", False, False),
        ("grasp", True, True), ("push", False, False), ("grasp", True, True)]]
    c = curves(rows, window=2)
    assert c["grasp"] == ([0, 2, 3, 5], [1.0, 0.5, 0.5, 1.0])
    assert c["push_then_grasp"] == ([2], [0.0])  # the grasp after the failed push does not count
    # both lines use the one stated window (2 attempts of their kind)
    ptg = [("push", False, True), ("grasp", True, True)] * 2 + [("push", False, True),
                                                             ("grasp", False, False)]
    c = curves([{"primitive": p, "grasp_success": g, "change_detected": ch}
                for p, g, ch in ptg], window=2)
    assert c["push_then_grasp"] == ([1, 3, 5], [1.0, 1.0, 0.5])
    assert c["grasp"] == ([1, 3, 5], [1.0, 1.0, 0.5])


def test_reads_jsonl_csv_and_multirun(tmp_path):
    _write_jsonl(tmp_path / "multi" / "0" / "log.jsonl", _rows(60, 0.3), torn=True)
    _write_jsonl(tmp_path / "multi" / "1" / "log.jsonl", _rows(60, 0.8))
    (tmp_path / "multi" / "1" / "config.yaml").write_text("ablation:\n  name: grasp_only\n")
    assert len(read_log(str(tmp_path / "multi" / "0" / "log.jsonl"))) == 60
    assert len(find_logs(str(tmp_path / "multi"))) == 2
    csv_path = tmp_path / "log.csv"
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["iteration", "primitive", "grasp_success",
                                          "change_detected"])
        w.writeheader()
        w.writerows(_rows(30, 0.5))
    assert read_log(str(csv_path))[1]["primitive"] == "grasp"
    out = tmp_path / "curves.png"
    assert main([str(tmp_path / "multi"), str(csv_path), "--window", "10",
                 "--out", str(out)]) == 0
    img = cv2.imread(str(out))
    assert img.shape == (500, 800, 3) and img.std() > 5


def test_bad_logs_name_the_file(tmp_path, capsys):
    bad = tmp_path / "log.jsonl"
    bad.write_text('{"primitive": "grasp"}\nnot json\n{"primitive": "push"}\n')
    with pytest.raises(LogError, match="log.jsonl:2"):
        read_log(str(bad))
    assert main([str(tmp_path / "missing")]) == 2
    assert "missing" in capsys.readouterr().err
    other = tmp_path / "x.jsonl"
    other.write_text('{"foo": 1}\n')
    with pytest.raises(LogError, match="needs fields"):
        read_log(str(other))


def test_the_png_goes_to_the_run_directory_never_the_current_one(tmp_path, monkeypatch, capsys):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    run = tmp_path / "runs" / "multi"
    _write_jsonl(run / "0" / "log.jsonl", _rows(30, 0.5))
    assert main([str(run), "--window", "5"]) == 0
    assert (run / "learning_curves.png").is_file() and list(cwd.iterdir()) == []
    assert str(run / "learning_curves.png") in capsys.readouterr().out  # the path is printed
    log = tmp_path / "loose" / "log.jsonl"
    _write_jsonl(log, _rows(30, 0.5))
    assert main([str(log)]) == 0 and (log.parent / "learning_curves.png").is_file()


def _log(outcomes):
    """Rows from a string: g = grasp held, x = grasp missed, p = push (changed the scene)."""
    return [{"iteration": i, "primitive": "push" if c == "p" else "grasp",
             "grasp_success": c == "g", "change_detected": c != "x"}
            for i, c in enumerate(outcomes)]


def test_summary_hand_computed():
    # iterations 0-9: g g x p g x x g p g  (grasps: 1 1 0 . 1 0 0 1 . 1)
    s = summarize(_log("ggxpgxxgpg"), window=4, marks=[3, 5, 10, 20], late=4)
    assert (s.iterations, s.grasps) == (10, 8)
    # @3: grasps of iterations 0-2 (g g x), @5: last 4 of g g x g, @10: last 4 of x x g g
    assert s.at == {3: 2 / 3, 5: 3 / 4, 10: 2 / 4, 20: None}
    assert s.final == 0.5
    # whole windows: ggxg 0.75 (it. 4), gxgx 0.5, xgxx 0.25, gxxg 0.5, xxgg 0.5
    assert (s.peak, s.peak_iteration) == (0.75, 4)
    assert s.late == 2 / 3  # iterations 6-9: x g . g
    with pytest.raises(LogError, match="no grasp"):
        summarize(_log("ppp"))


def test_summary_tables_group_seeds_that_share_a_label():
    runs = {"full": _log("gggg"), "full'": _log("ggxx"), "grasp_only": _log("gxgx")}
    text = summary_tables(runs, window=2, marks=[4], late=2)
    lines = text.splitlines()
    assert lines[2].startswith("| full | 1.000 | 1.000 | 1.000 (1) | 1.000 |")
    assert lines[3].startswith("| full' | 0.000 |")
    assert "| full | 2 | 0.500 (0.000-1.000) | 0.500 (0.000-1.000) |" in text
    assert "| grasp_only | 1 | 0.500 | 0.500 |" in text  # last 2 grasps: g x
    # one run per label: no seed table
    assert "seeds" not in summary_tables({"a": _log("gg")}, window=2)


def test_table_from_gzipped_logs_named_by_file(tmp_path, capsys):
    rows = _log("gxp" * 40)
    for name in ("s0_full.jsonl.gz", "s1_full.jsonl.gz"):
        with gzip.open(tmp_path / name, "wt") as f:
            f.writelines(json.dumps(r) + "\n" for r in rows)
    assert run_label(str(tmp_path / "s0_full.jsonl.gz")) == "s0_full"
    out = tmp_path / "c.png"
    assert main([str(tmp_path / "s0_full.jsonl.gz"), str(tmp_path / "s1_full.jsonl.gz"),
                 "--labels", "full", "full", "--table", "--window", "10", "--marks", "60",
                 "--late", "40", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| full | 0.500 | 0.500 |" in text and "| full | 2 | 0.500 (0.500-0.500) |" in text
    assert out.is_file()


def test_table_refuses_bad_input_by_name(tmp_path, capsys):
    _write_jsonl(tmp_path / "pushes" / "log.jsonl", _log("pppp"))
    assert main([str(tmp_path / "pushes"), "--table"]) == 2
    assert "no grasp attempt" in capsys.readouterr().err
    _write_jsonl(tmp_path / "ok" / "log.jsonl", _log("gg"))
    assert main([str(tmp_path / "ok"), "--table", "--late", "0"]) == 2
    assert "--late" in capsys.readouterr().err
    assert main([str(tmp_path / "ok"), "--table", "--marks", "0"]) == 2
    assert "--marks" in capsys.readouterr().err
    txt = tmp_path / "log.txt"
    txt.write_text("{}\n")
    assert main([str(txt)]) == 2 and "ends in one of" in capsys.readouterr().err
    broken = tmp_path / "cut.jsonl.gz"
    broken.write_bytes(b"not gzip at all")
    assert main([str(broken)]) == 2 and "cut.jsonl.gz" in capsys.readouterr().err

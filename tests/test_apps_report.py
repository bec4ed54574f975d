"""Reports: tables in the paper's layout, JSON agreeing with the metrics, PNG/MP4 images."""

import json
import math

import cv2
import numpy as np
import pytest

from pushgrasp.apps.report import (
    QMAP_SIZE,
    family,
    markdown_report,
    qmap_image,
    write_mp4,
    write_qmap_png,
    write_report,
)
from pushgrasp.learning.metrics import Step, scenario_metrics, summarize_run
from pushgrasp.workcell import Action


def _metrics():
    cleared = summarize_run([Step("grasp", True, True, True, 0)], 1)
    failed = summarize_run([Step("push", True, False, True, 1), Step("grasp", True, True, True, 1)]
                           + [Step("grasp", True, False, False, 1)] * 11, 2)
    return {"random26": scenario_metrics([cleared, failed]),
            "challenging/00": scenario_metrics([cleared]),
            "novel/02": scenario_metrics([failed]),
            "mycase": scenario_metrics([cleared])}, [cleared, failed]


def test_families():
    assert [family(n) for n in ("random26", "challenging/01", "novel/00", "file")] == [
        "random", "challenging", "novel", "other"]


def test_markdown_has_the_paper_tables_and_definitions():
    m, _ = _metrics()
    md = markdown_report(m, {"checkpoint": "x.pt", "training_iterations": 2500},
                         max_failures=10, max_actions=50)
    assert "- trained for: 2,500 training iterations" in md.splitlines()[3]
    for title in ("Table 2.", "Table 3.", "Table 4.", "Other scenarios",
                  "eq. 46", "eq. 47", "Completion", "more than 10 consecutive"):
        assert title in md
    # random26: 1 of 2 runs cleared; grasp success (100 + 1/12*100)/2; ratio (VPG's): grasp
    # attempts / actions of the cleared run, 1 / 1
    row = next(ln for ln in md.splitlines() if ln.startswith("| random26 "))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "50.0 %"
    assert cells[2] == f"{(100 + 100 / 12) / 2:.1f} %"
    assert cells[3] == "100.0 %"
    assert cells[6] == "80.0 % / 50.5 % / 77.1 %"  # the paper's Table 2
    assert cells[7] == "9.5-90.5 %"  # Wilson's 95 % interval of 1 completion in 2 runs
    row = next(ln for ln in md.splitlines() if ln.startswith("| novel/02 "))
    assert "n/a" in row  # no run completed: VPG's ratio is undefined


def test_completion_interval_is_wilsons_score_interval():
    """Against values worked by hand from Wilson's formula (z = 1.96): 26 of 30 runs,
    30 of 30, 0 of 30 and 1 of 2; the interval holds the measured share and narrows with n."""
    from pushgrasp.learning.metrics import wilson_interval

    assert wilson_interval(26, 30) == pytest.approx((70.32, 94.69), abs=0.01)
    assert wilson_interval(30, 30) == pytest.approx((88.65, 100.0), abs=0.01)
    assert wilson_interval(0, 30) == pytest.approx((0.0, 11.35), abs=0.01)
    assert wilson_interval(1, 2) == pytest.approx((9.45, 90.55), abs=0.01)
    lo30, hi30 = wilson_interval(24, 30)
    lo120, hi120 = wilson_interval(96, 120)
    assert lo30 < lo120 < 80.0 < hi120 < hi30
    for bad in ((3, 2), (-1, 5), (0, 0)):
        with pytest.raises(ValueError, match="successes"):
            wilson_interval(*bad)
    m = scenario_metrics([summarize_run([Step("grasp", True, True, True, 0)], 1)] * 30)
    assert (m.completion, m.completion_low) == (100.0, pytest.approx(88.65, abs=0.01))


def test_write_report_json_round_trip(tmp_path):
    m, runs = _metrics()
    paths = write_report(str(tmp_path), m, {"random26": [r.as_dict() for r in runs]},
                         {"checkpoint": "x.pt"})
    data = json.loads(open(paths["json"]).read())
    assert data["scenarios"]["random26"]["metrics"]["completion"] == pytest.approx(50.0)
    assert data["scenarios"]["random26"]["runs"][1]["ended_by"] == "failures"
    assert data["scenarios"]["novel/02"]["paper"] == [100.0, 95.8, 100.0]
    assert open(paths["markdown"]).read().startswith("# pushgrasp evaluation report")
    assert not list(tmp_path.glob("*.tmp*"))


def test_qmap_png_marks_the_chosen_action(tmp_path):
    color = np.full((224, 224, 3), 128, np.uint8)
    grasp_q = np.zeros((36, 224, 224), np.float32)
    grasp_q[9, 100, 60] = 1.0
    push_q = np.random.default_rng(0).random((224, 224)).astype(np.float32)
    action = Action("grasp", 9, 100, 60, 1.0)
    img = qmap_image(color, push_q, grasp_q, action)
    assert img.shape == QMAP_SIZE + (3,)
    # the white circle: radius 14 around the action's upscaled pixel in the right (grasp) panel
    cy, cx = 32 + 201, 448 + 72 + 121
    ring = [img[int(round(cy + 14 * math.sin(a))), int(round(cx + 14 * math.cos(a)))]
            for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)]
    assert np.mean([p.min() for p in ring]) > 200
    # a colour bar beside each panel: jet from red (the panel's max Q) at the top to blue
    # (its min) at the bottom
    for x0 in (448, 448 + 72 + 448):
        top, bottom = img[32 + 2, x0 + 14], img[32 + 445, x0 + 14]
        assert top[0] > 100 and top[2] < 60 and bottom[2] > 100 and bottom[0] < 60, (top, bottom)
    path = write_qmap_png(str(tmp_path / "q.png"), color, push_q, grasp_q, action)
    back = cv2.imread(path)
    assert back.shape == QMAP_SIZE + (3,) and back.std() > 5
    with pytest.raises(ValueError, match="does not match"):
        qmap_image(color, push_q[:10], grasp_q, action)
    assert qmap_image(color, None, grasp_q, action).shape == QMAP_SIZE + (3,)  # grasp only


def test_qmap_mark_points_along_the_rotation_of_the_networks_count():
    """The mark's line runs along rotation r of the action's own count (model.num_rotations):
    r = 4 of 16 is 90 degrees (down the panel: rows follow y), r = 4 of 36 is 40 degrees."""
    color = np.full((224, 224, 3), 128, np.uint8)
    q = np.zeros((224, 224), np.float32)
    cy, cx = 32 + 201, 448 + 72 + 121  # the action's upscaled pixel in the grasp panel
    for k, degrees in ((16, 90.0), (36, 40.0)):
        img = qmap_image(color, q, q, Action("grasp", 4, 100, 60, 0.0, num_rotations=k))
        on_line = [img[int(round(cy + d * math.sin(math.radians(a)))),
                       int(round(cx + d * math.cos(math.radians(a))))].min()
                   for d in (20, 24) for a in (degrees, degrees + 50)]
        assert min(on_line[0], on_line[2]) > 200 and max(on_line[1], on_line[3]) < 200, k


def test_mp4(tmp_path):
    frames = [np.full((64, 96, 3), 40 * i, np.uint8) for i in range(4)]
    path = write_mp4(str(tmp_path / "run.mp4"), frames, fps=2)
    cap = cv2.VideoCapture(path)
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 4
    assert write_mp4(str(tmp_path / "none.mp4"), []) is None


def test_vpg_cases_get_vpgs_table_ii_layout():
    m, _ = _metrics()
    metrics = {"vpg/test-10-obj-00": m["challenging/00"], "vpg/test-10-obj-01": m["novel/02"]}
    md = markdown_report(metrics, {})
    assert "VPG's Table II layout" in md
    rows = [ln for ln in md.splitlines() if ln.startswith("| test-10-obj-") or "**Mean**" in ln]
    assert [r.split("|")[1].strip() for r in rows] == ["test-10-obj-00", "test-10-obj-01",
                                                       "**Mean** (2 cases)"]
    mean = [c.strip() for c in rows[-1].strip("|").split("|")]
    # completion (100 + 0) / 2; grasp success (100 + 100/12) / 2
    assert mean[1] == "50.0 %" and mean[2] == f"{(100 + 100 / 12) / 2:.1f} %"
    assert "Table 3." not in md  # the vpg rows are not mixed into the paper's tables


def test_report_names_the_robot_settings_an_evaluation_changed():
    """A changed simulation setting (``robot.gripper.closing_speed=0.15``) is named in the report
    beside the backend, so the run can be reproduced; the shipped preset names none, on either
    backend."""
    from hydra import compose, initialize_config_module

    from pushgrasp.apps.config import CONFIG_MODULE, eval_config, register, robot_changed

    register()
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        assert robot_changed(eval_config(compose("eval")).robot) == {}
        assert robot_changed(eval_config(compose("eval", overrides=["robot=real"])).robot) == {}
        slow = robot_changed(eval_config(compose("eval", overrides=[
            "robot.gripper.closing_speed=0.15", "robot.scene.out_margin=0.01"])).robot)
    assert slow == {"gripper.closing_speed": 0.15, "scene.out_margin": 0.01}
    text = markdown_report({}, {"robot": "sim", "robot_changed": slow})
    assert ("- robot: `sim` with `gripper.closing_speed=0.15`, `scene.out_margin=0.01` "
            "(the rest `robot=sim`'s)") in text
    assert "- robot: `sim`\n" in markdown_report({}, {"robot": "sim", "robot_changed": {}})


def test_report_names_the_selection_rule_and_workcell_settings_an_evaluation_set():
    """``edge_first_pixels=10``, ``no_change_skip_pixels=2`` and ``workcell.view_margin_pixels=12``
    given to an evaluation are named in its report ("also set"); the defaults name nothing."""
    from hydra import compose, initialize_config_module

    from pushgrasp.apps.config import (
        CONFIG_MODULE,
        eval_config,
        evaluation_settings_changed,
        register,
    )

    register()
    with initialize_config_module(CONFIG_MODULE, version_base="1.3"):
        assert evaluation_settings_changed(eval_config(compose("eval", overrides=[
            "preset=paper"]))) == {}
        given = evaluation_settings_changed(eval_config(compose("eval", overrides=[
            "preset=paper", "edge_first_pixels=10", "no_change_skip_pixels=2",
            "workcell.view_margin_pixels=12"])))
    assert given == {"edge_first_pixels": 10, "no_change_skip_pixels": 2,
                     "workcell.view_margin_pixels": 12}
    text = markdown_report({}, {"settings_changed": given})
    assert ("- also set: `edge_first_pixels=10`, `no_change_skip_pixels=2`, "
            "`workcell.view_margin_pixels=12`") in text
    assert "also set" not in markdown_report({}, {"settings_changed": {}})

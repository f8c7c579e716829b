"""The harvest demo: scenario files and their validation, the Recorder, the report built from a synthetic record,
the pictures of a tiny synthetic record, and one end-to-end run of scripts/demo on config/scenarios/test_small.yaml
(the whole simulated cell under a private ROS master)."""

import json
import math
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image, ImageChops

from multi_arm_planner import Cell
from multi_arm_planner.demo import (Recorder, ScenarioError, arm_distances, build_report, executed_commits,
                                    json_ready, load_scenario, parse_scenario, pose_matrix, report_markdown,
                                    rotation_rpy, summary_table)
from multi_arm_planner.demo_render import motion_intervals, render_animation, render_timeline

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "config" / "scenarios"
ARMS = ["left_arm", "right_arm"]
TOOL_FORWARD = [-math.pi / 2, 0.0, 0.0]  # tool z along world +y, into the row

VALID = """
name: small
planner: rrt
canopy:
  - {name: stem, type: cylinder, radius: 0.01, length: 0.8, xyz: [0.0, 0.7, 0.45]}
  - {name: leaf, type: box, size: [0.1, 0.1, 0.01], xyz: [0.1, 0.6, 0.5], rpy: [-0.3, 0.0, 0.0]}
fruit:
  - {name: a, xyz: [-0.3, 0.45, 0.5], rpy: [-1.5708, 0.0, 0.0]}
  - {name: b, xyz: [0.3, 0.45, 0.5], rpy: [-1.5708, 0.0, 0.0], assign_to: right_arm, priority: 2, wave: 1,
     expect: reached}
"""


# ---- scenarios -----------------------------------------------------------------------------------------------------
def test_a_valid_scenario_parses_with_defaults():
    s = parse_scenario(VALID, ARMS)
    assert (s.name, s.planner, s.description) == ("small", "rrt", "")
    assert s.timeout == 60.0 + 10.0 * 2
    assert [(o.name, o.type, o.dimensions) for o in s.canopy] == [("stem", "cylinder", [0.01, 0.8]),
                                                                 ("leaf", "box", [0.1, 0.1, 0.01])]
    np.testing.assert_allclose(s.canopy[0].pose, pose_matrix([0.0, 0.7, 0.45], [0, 0, 0]))
    a, b = s.fruit
    assert (a.assign_to, a.priority, a.wave, a.expect) == ("", 0, 0, None)
    assert (b.assign_to, b.priority, b.wave, b.expect) == ("right_arm", 2, 1, "reached")
    np.testing.assert_allclose(b.pose[:3, 3], [0.3, 0.45, 0.5])


def test_rpy_is_the_urdf_convention():
    np.testing.assert_allclose(rotation_rpy([0.0, 0.0, math.pi / 2]) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rotation_rpy(TOOL_FORWARD) @ [0, 0, 1], [0, 1, 0], atol=1e-12)
    # roll first, then pitch, then yaw, about the fixed axes: R = Rz(yaw) Ry(pitch) Rx(roll)
    r, p, y = 0.3, -0.7, 1.1
    rx = rotation_rpy([r, 0, 0])
    ry = rotation_rpy([0, p, 0])
    rz = rotation_rpy([0, 0, y])
    np.testing.assert_allclose(rotation_rpy([r, p, y]), rz @ ry @ rx, atol=1e-12)


@pytest.mark.parametrize("old,new,message", [
    ("name: small", "name: small\ncolour: red", "unknown key(s) 'colour'"),
    ("planner: rrt", "planner: prm", "planner: 'prm' is not one of"),
    ("planner: rrt", "planner: rrt\ntimeout: -1", "timeout: must be positive"),
    ("name: small", "name: [small]", "name: expected a string"),
    ("name: a, xyz", "name: a, size: 3, xyz", "fruit[0]: unknown key(s) 'size'"),
    ("[-0.3, 0.45, 0.5]", "[-0.3, 0.45]", "fruit[0].xyz: expected a list of 3 numbers"),
    ("[-0.3, 0.45, 0.5]", "[-0.3, 0.45, high]", "fruit[0].xyz[2]: expected a finite number"),
    ("[-0.3, 0.45, 0.5]", "[-0.3, 0.45, .nan]", "fruit[0].xyz[2]: expected a finite number"),
    ("assign_to: right_arm", "assign_to: middle_arm", "fruit[1].assign_to: unknown arm 'middle_arm'"),
    ("assign_to: right_arm", "assign_to: 3", "fruit[1].assign_to: expected a string"),
    ("priority: 2", "priority: 300", "fruit[1].priority: expected an integer 0..255"),
    ("priority: 2", "priority: true", "fruit[1].priority: expected an integer"),
    ("priority: 2", "priority: 1.5", "fruit[1].priority: expected an integer"),
    ("wave: 1", "wave: -1", "fruit[1].wave: expected an integer >= 0"),
    ("expect: reached", "expect: picked", "fruit[1].expect: 'picked' is not one of"),
    ("name: b", "name: a", "fruit[1].name: 'a' is used twice"),
    ("name: b", "name: b c", "must be letters, digits"),
    ("type: cylinder", "type: cone", "canopy[0].type: 'cone' is not one of"),
    ("radius: 0.01, length: 0.8", "radius: 0.01", "a cylinder takes exactly radius and length, got radius"),
    ("size: [0.1, 0.1, 0.01]", "radius: 0.1", "a box takes exactly size, got radius"),
    ("size: [0.1, 0.1, 0.01]", "size: [0.1, 0.0, 0.01]", "canopy[1].size: every side must be positive"),
    ("length: 0.8", "length: -0.8", "canopy[0].length: must be positive"),
    ("name: leaf", "name: stem", "canopy[1].name: 'stem' is used twice"),
    ("name: leaf", "name: ground", "canopy[1].name: the cell already has an object 'ground'"),
    ("xyz: [0.1, 0.6, 0.5]", "xyz: {x: 1}", "canopy[1].xyz: expected a list of 3 numbers"),
])
def test_scenario_errors_say_where_and_what(old, new, message):
    assert old in VALID
    with pytest.raises(ScenarioError) as e:
        parse_scenario(VALID.replace(old, new, 1), ARMS, cell_objects=["base_box", "ground"])
    assert message in str(e.value)


@pytest.mark.parametrize("text,message", [
    ("name: x\nfruit: []", "fruit: expected a non-empty list"),
    ("name: x", "missing key(s) 'fruit'"),
    ("- just\n- a list", "expected a mapping"),
    ("name: x\nfruit: [a\n", "not valid YAML"),
    ("name: x\ncanopy: {stem: 1}\nfruit: [{name: a, xyz: [0, 0, 0], rpy: [0, 0, 0]}]", "canopy: expected a list"),
])
def test_scenario_structure_errors(text, message):
    with pytest.raises(ScenarioError) as e:
        parse_scenario(text, ARMS)
    assert message in str(e.value)


def test_load_scenario_names_the_file(tmp_path, cell):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(str(tmp_path / "missing.yaml"), cell)
    bad = tmp_path / "bad.yaml"
    bad.write_text(VALID.replace("right_arm", "left_hand"))
    with pytest.raises(ScenarioError) as e:
        load_scenario(str(bad), cell)
    assert str(e.value).startswith(f"{bad}: fruit[1].assign_to: unknown arm 'left_hand'")


@pytest.fixture(scope="module")
def harvest_cell():
    """The default cell with the harvest's canopy, and the harvest scenario."""
    cell = Cell.load()
    scenario = load_scenario(str(SCENARIOS / "harvest.yaml"), cell)
    for o in scenario.canopy:
        cell.add_object(o.name, o.type, o.dimensions, o.pose)
    return cell, scenario


def test_the_harvest_is_the_issues_scenario(harvest_cell):
    _, s = harvest_cell
    assert len(s.fruit) >= 20 and len(s.canopy) >= 10
    any_arm = [f for f in s.fruit if not f.assign_to]
    assert len(any_arm) > len(s.fruit) / 2
    assert [f.name for f in s.fruit if f.expect == "rejected"]


def test_harvest_fruit_are_reachable_from_home_as_the_file_says(harvest_cell):
    """Each fruit's arm (or some arm, for an any-arm fruit) has a naive plan from home through the canopy; the ones
    expected rejected have none for any arm."""
    cell, s = harvest_cell
    for f in s.fruit:
        arms = [f.assign_to] if f.assign_to else cell.arms
        reachable = [a for a in arms
                     if cell.naive_plan(a, cell.home[cell.arm_slice(a)], f.pose, 0.0, 1.0).success]
        if f.expect == "rejected":
            assert not reachable, f.name
        else:
            assert reachable, f.name


def test_every_shipped_scenario_parses(cell):
    files = sorted(SCENARIOS.glob("*.yaml"))
    assert {p.name for p in files} >= {"harvest.yaml", "test_small.yaml"}
    for path in files:
        load_scenario(str(path), cell)


# ---- a synthetic run -----------------------------------------------------------------------------------------------
def synthetic_record(cell):
    """Two arms each picking one fruit along real naive plans (joint states sampled every 50 ms), one fruit no arm
    reaches; the right arm's plan was reworked in its first second."""
    s = parse_scenario("""
name: synthetic
canopy: [{name: stem, type: cylinder, radius: 0.012, length: 0.8, xyz: [0.0, 0.7, 0.45]}]
fruit:
  - {name: a, xyz: [-0.3, 0.45, 0.5], rpy: [-1.5708, 0, 0], assign_to: left_arm}
  - {name: b, xyz: [0.3, 0.45, 0.6], rpy: [-1.5708, 0, 0], assign_to: right_arm, expect: reached}
  - {name: c, xyz: [1.5, 0.0, 0.5], rpy: [-1.5708, 0, 0], expect: rejected}
""", cell.arms)
    goals = {i + 1: f for i, f in enumerate(s.fruit)}
    rec = Recorder({a: cell.arm_joint_names(a) for a in cell.arms}, goals, t0=100.0)
    trajectories = {}
    for goal_id, f, start in ((1, s.fruit[0], 100.4), (2, s.fruit[1], 100.5)):
        arm = f.assign_to
        plan = cell.naive_plan(arm, cell.home[cell.arm_slice(arm)], f.pose, start, 1.0)
        assert plan.success
        trajectories[arm] = plan.trajectory
        rec.on_committed(goal_id, arm, committed=start - 0.1, planning_started=start - 0.25, planning_time=0.02,
                         estimate=0.15, attempt=goal_id, reworks=goal_id - 1,
                         reworked=[(0.0, 1.0)] if goal_id == 2 else [], start=start,
                         duration=plan.trajectory.duration)
    rec.on_log_line(100.1, "10:00:00 WARN  [commander] goal 2: the plan conflicts with what was committed")
    rec.on_log_line(100.2, "10:00:00 INFO  [commander] left_arm: making way, home in 1.20 s")
    rec.on_log_line(100.2, "10:00:00 WARN  [commander] goal 99: not one of ours")
    end = max(t.end_time for t in trajectories.values()) + 0.2
    for t in np.arange(100.0, end, 0.05):
        for arm, traj in trajectories.items():  # one message per arm, as the simulated controllers publish
            names = cell.arm_joint_names(arm)
            rec.on_joint_state(t, names, list(traj.sample(t)))
    rec.on_safety(end, 0, "", 0.05)
    status = {"left_arm": ("idle", "", ["1: reached"]),
              "right_arm": ("idle", "", ["2: reached", "3: rejected (no arm can reach the pose (...))", "7: reached"])}
    rec.on_status(end, status, {"reached": 2, "rejected": 1}, reworks=1, queue=0)
    return rec, rec.record(s, end)


@pytest.fixture(scope="module")
def synthetic(cell):
    return synthetic_record(cell)


def test_the_recorder_keeps_outcomes_commits_refusals_and_joint_states(synthetic):
    rec, r = synthetic
    assert {g: o["outcome"] for g, o in r["outcomes"].items()} == {1: "reached", 2: "reached", 3: "rejected"}
    assert r["outcomes"][3]["reason"] == "no arm can reach the pose (...)"
    assert rec.finished([1, 2, 3]) and not rec.finished([1, 4])
    assert [(c["goal_id"], c["arm"], c["reworks"]) for c in r["commits"]] == [(1, "left_arm", 0), (2, "right_arm", 1)]
    assert r["commits"][0]["start"] == pytest.approx(0.4)
    assert r["refusals"] == [{"goal_id": 2, "reason": "the plan conflicts with what was committed",
                              "t": pytest.approx(0.1)}]
    assert r["make_way"] == [{"arm": "left_arm", "t": pytest.approx(0.2)}]
    js = r["joint_states"]["left_arm"]
    assert len(js["t"]) == len(js["q"]) > 10 and js["t"][0] == pytest.approx(0.0) and len(js["q"][0]) == 6
    lines = rec.take_lines()
    assert any("right_arm takes b (goal 2, attempt 2)" in line and "1 rework(s)" in line for line in lines)
    assert any("c REJECTED" in line for line in lines) and any("left_arm makes way" in line for line in lines)
    assert not any("goal 99" in line or "goal 7" in line for line in lines)
    assert rec.take_lines() == []


def test_arm_distances_are_the_cells_clearance_of_the_recorded_states(cell, synthetic):
    _, r = synthetic
    times, d = arm_distances(cell, r["joint_states"])
    assert len(times) == len(r["joint_states"]["left_arm"]["t"])
    q = cell.home.copy()
    for arm in cell.arms:
        q[cell.arm_slice(arm)] = r["joint_states"][arm]["q"][7]
    assert d[7] == pytest.approx(cell.clearance(q)["arm_arm"])
    assert np.all(d > 0)


def test_the_report_of_a_clean_run(cell, synthetic):
    _, r = synthetic
    _, d = arm_distances(cell, r["joint_states"])
    report = build_report(r, d)
    assert report["success"], report["problems"]
    goals = {g["fruit"]: g for g in report["goals"]}
    assert goals["b"]["arm"] == "right_arm" and goals["b"]["outcome"] == "reached" and goals["b"]["as_expected"]
    assert goals["b"]["reworks"] == 1 and goals["b"]["reworked_s"] == pytest.approx(1.0)
    assert goals["b"]["planning_ms"] == pytest.approx(20.0) and goals["b"]["refused"] == 1
    assert goals["a"]["waited_s"] == pytest.approx(0.4 - 0.15 - 0.02)
    assert goals["a"]["executed_s"] == pytest.approx(r["commits"][0]["end"] - r["commits"][0]["start"])
    assert goals["c"]["outcome"] == "rejected" and goals["c"]["arm"] == "" and goals["c"]["executed_s"] is None
    t = report["totals"]
    assert t["outcomes"]["reached"] == 2 and t["outcomes"]["rejected"] == 1 and t["reworks"] == 1
    assert t["min_arm_arm_distance"] == pytest.approx(float(np.min(d))) and t["collisions"] == 0
    assert t["refused_attempts"] == 1 and t["make_way_moves"] == 1
    assert report["per_arm"]["left_arm"]["reached"] == 1
    text = json.dumps(json_ready(report))  # strict JSON: no NaN or infinity
    assert "Infinity" not in text and "NaN" not in text
    md = report_markdown(report)
    assert "| b | 2 | right_arm | reached |" in md and "timeline.png" in md and "cell.gif" in md
    summary = summary_table(report, "/somewhere/demo_output")
    assert summary.splitlines()[-1] == "Report and pictures: /somewhere/demo_output" and "Result: success" in summary


def test_the_report_fails_a_run_with_a_collision_a_surprise_or_a_cell_failure(cell, synthetic):
    _, r = synthetic
    _, d = arm_distances(cell, r["joint_states"])
    bad = dict(r, safety=dict(r["safety"], collisions=2, last_collision="left_tool0 / right_tool0 at 3.2"),
               outcomes={**r["outcomes"], 2: dict(r["outcomes"][2], outcome="discarded", reason="retries")},
               failure="the commander stopped publishing its status")
    report = build_report(bad, np.concatenate([d, [-0.01]]))
    assert not report["success"]
    problems = "\n".join(report["problems"])
    assert "the commander stopped" in problems and "2 collision(s)" in problems
    assert "b: expected reached, got discarded (retries)" in problems and "1 recorded joint states" in problems
    assert "FAILED" in summary_table(report, "out")
    unfinished = build_report(dict(r, outcomes={1: r["outcomes"][1]}), d)
    assert [g["outcome"] for g in unfinished["goals"]] == ["reached", "unfinished", "unfinished"]
    assert not unfinished["success"]  # c was expected rejected


def test_a_stopped_motion_ends_where_the_next_attempt_began():
    commits = [{"arm": "a", "planning_started": 1.0, "start": 1.2, "end": 5.0},
               {"arm": "a", "planning_started": 3.0, "start": 3.2, "end": 4.0},
               {"arm": "b", "planning_started": 0.0, "start": 0.2, "end": 9.0}]
    out = executed_commits({"commits": commits}, "a")
    assert [(c["start"], c["end"]) for c in out] == [(1.2, 3.0), (3.2, 4.0)]


def test_motion_intervals_bridge_short_pauses():
    t = np.arange(0.0, 3.0, 0.01)
    q = np.zeros((len(t), 6))
    q[:, 0] = np.clip(t - 1.0, 0.0, 0.5) + np.clip(t - 1.6, 0.0, 0.4) + np.clip(t - 2.5, 0.0, 0.2)
    (a, da), (b, db) = motion_intervals(t, q, speed=0.1, gap=0.15)
    assert a == pytest.approx(1.0, abs=0.02) and a + da == pytest.approx(2.0, abs=0.02)  # 1.5..1.6 bridged
    assert b == pytest.approx(2.5, abs=0.02) and b + db == pytest.approx(2.7, abs=0.02)
    assert motion_intervals([0.0], [[0.0] * 6]) == []


def _not_blank(image):
    rgb = image.convert("RGB")
    assert len(rgb.getcolors(maxcolors=1 << 16) or range(1 << 16)) > 20  # more than a few flat colours
    return rgb


def test_the_pictures_of_a_synthetic_record(cell, synthetic, tmp_path):
    _, r = synthetic
    times, d = arm_distances(cell, r["joint_states"])
    render_timeline(r, times, d, str(tmp_path / "timeline.png"))
    render_animation(cell, r, str(tmp_path / "cell.gif"), max_frames=12, size=(3.0, 2.4), dpi=60)
    with Image.open(tmp_path / "timeline.png") as png:
        assert png.format == "PNG" and png.size[0] > 500
        _not_blank(png)
    with Image.open(tmp_path / "cell.gif") as gif:
        assert gif.format == "GIF" and gif.size == (180, 144) and gif.n_frames == 12
        first = _not_blank(gif).copy()
        gif.seek(gif.n_frames - 1)
        last = _not_blank(gif)
        assert ImageChops.difference(first, last).getbbox() is not None  # the arms moved


def test_an_animation_needs_joint_states(cell, synthetic, tmp_path):
    _, r = synthetic
    with pytest.raises(ValueError, match="no joint states"):
        render_animation(cell, dict(r, joint_states={}), str(tmp_path / "x.gif"))


# ---- end to end ----------------------------------------------------------------------------------------------------
def test_scripts_demo_harvests_the_small_scenario(tmp_path):
    """The whole cell (private master) on config/scenarios/test_small.yaml: the three reachable fruit reached, the
    fourth rejected at once, no collision, the report and both pictures written, nothing left running."""
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "demo"), "--scenario",
                           str(SCENARIOS / "test_small.yaml"), "--output", str(out)],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    port = re.search(r"private ROS master on port (\d+)", proc.stdout).group(1)
    running = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout.splitlines()
    assert not [p for p in running if f"rosmaster --core -p {port}" in p]
    report = json.loads((out / "report.json").read_text())
    outcomes = {g["fruit"]: g["outcome"] for g in report["goals"]}
    assert outcomes == {"left_side": "reached", "right_side": "reached", "middle": "reached", "too_far": "rejected"}
    too_far = next(g for g in report["goals"] if g["fruit"] == "too_far")
    assert "no arm can reach the pose" in too_far["reason"]
    assert report["success"] and report["totals"]["collisions"] == 0
    assert report["totals"]["recorded_states_in_contact"] == 0 and report["totals"]["min_arm_arm_distance"] > 0
    assert {g["arm"] for g in report["goals"] if g["fruit"] in ("left_side", "right_side")} == set(ARMS)
    for name, kind in (("timeline.png", "PNG"), ("cell.gif", "GIF")):
        with Image.open(out / name) as image:
            assert image.format == kind
            _not_blank(image)
    assert "| too_far |" in (out / "report.md").read_text()
    assert f"Report and pictures: {out}" in proc.stdout
    assert "reached by" in proc.stdout and "takes left_side" in proc.stdout  # the live progress

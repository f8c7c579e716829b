"""The harvest demo: scenario files and their validation, the Recorder fed with GoalEvent messages, the arm-arm
distance at common instants, the report and its verdict on a synthetic record, the pictures of it, and one
end-to-end run of scripts/demo on config/scenarios/test_small.yaml (the whole simulated cell under a private ROS
master)."""

import json
import math
import pathlib
import re
import subprocess
import sys

import genpy
import numpy as np
import pytest
from PIL import Image, ImageChops

from multi_arm_planner import Cell
from multi_arm_planner.demo_recorder import Recorder, executed_commits, waited
from multi_arm_planner.demo_render import motion_intervals, render_animation, render_timeline
from multi_arm_planner.demo_report import (arm_distances, arm_states, build_report, json_ready, report_markdown,
                                           summary_table)
from multi_arm_planner.demo_scenario import ScenarioError, load_scenario, parse_scenario, pose_matrix, rotation_rpy
from multi_arm_planner.msg import DualCommanderStatus, GoalEvent, GroupCommanderStatus, SafetyStatus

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
    assert (a.assign_to, a.priority, a.wave, a.expect) == ("", 0, 0, "reached")  # expect's default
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
def event(kind, goal_id, t, arm="", start=None, end=None, **fields):
    """A GoalEvent message as the commander publishes it (no master needed to build one)."""
    e = GoalEvent(goal_id=goal_id, event=kind, arm=arm, **fields)
    e.header.stamp = genpy.Time.from_sec(t)
    if start is not None:
        e.start_time, e.end_time = genpy.Time.from_sec(start), genpy.Time.from_sec(end)
    return e


def status(t, states, reworks=0, **counters):
    msg = DualCommanderStatus(reworks=reworks, arms=[GroupCommanderStatus(arm=a, status=s) for a, s in states.items()],
                              **counters)
    msg.header.stamp = genpy.Time.from_sec(t)
    return msg


def safety(t, collisions=0, last="", min_ever=0.05):
    msg = SafetyStatus(collisions=collisions, last_collision=last, min_arm_arm_distance_ever=min_ever)
    msg.header.stamp = genpy.Time.from_sec(t)
    return msg


SYNTHETIC = """
name: synthetic
canopy: [{name: stem, type: cylinder, radius: 0.012, length: 0.8, xyz: [0.0, 0.7, 0.45]}]
fruit:
  - {name: a, xyz: [-0.3, 0.45, 0.5], rpy: [-1.5708, 0, 0], assign_to: left_arm}
  - {name: b, xyz: [0.3, 0.45, 0.6], rpy: [-1.5708, 0, 0], assign_to: right_arm, expect: reached}
  - {name: c, xyz: [1.5, 0.0, 0.5], rpy: [-1.5708, 0, 0], expect: rejected}
"""
IDS = (11, 12, 13)  # the ids the commander answered (an earlier client had sent ten goals)
LEFT_PERIOD, RIGHT_OFFSET = 0.05, 0.025  # each arm's joint states at its own instants


def synthetic_record(cell):
    """Two arms each picking one fruit along real naive plans, one fruit no arm reaches; the right arm's plan was
    reworked in its first second after a refused attempt, and the left arm made way for it. The arms' joint states
    are sampled every 50 ms, the right arm's 25 ms after the left's."""
    s = parse_scenario(SYNTHETIC, cell.arms)
    rec = Recorder(cell.arms, t0=100.0)
    for goal_id, f in zip(IDS, s.fruit):
        rec.add_goal(goal_id, f)
    trajectories = {}
    events = [event("received", i, 100.0) for i in IDS] + [event("received", 99, 100.0), event("reached", 99, 100.01)]
    events += [event("refused", 13, 100.02, "left_arm", reason_code="unreachable", reason="no IK solution"),
               event("rejected", 13, 100.05, "right_arm", reason_code="unreachable",
                     reason="no arm can reach the pose (...)"),
               event("refused", 12, 100.1, "right_arm", attempt=1, reason_code="commit_conflict",
                     reason="the plan conflicts with what was committed"),
               event("make_way", 12, 100.2, "left_arm", reason_code="goal_blocked", reason="in the way"),
               event("committed", 0, 100.2, "left_arm", start=100.2, end=100.21)]  # the move home: no goal's
    for goal_id, f, start in ((11, s.fruit[0], 100.4), (12, s.fruit[1], 100.5)):
        arm = f.assign_to
        plan = cell.naive_plan(arm, cell.home[cell.arm_slice(arm)], f.pose, start, 1.0)
        assert plan.success
        trajectories[arm] = plan.trajectory
        reworked = [(0.0, 1.0)] if goal_id == 12 else []
        committed = event("committed", goal_id, start - 0.1, arm, start, plan.trajectory.end_time,
                          planning_time=0.02, estimate=0.15, attempt=goal_id - 10, reworks=len(reworked),
                          reworked_start=[a for a, _ in reworked], reworked_end=[b for _, b in reworked])
        # The right arm's start is reported before its commit, without the goal, as the commander's watcher can.
        started = event("started", goal_id if arm == "left_arm" else 0, start, arm, start, plan.trajectory.end_time)
        events += [committed, started] if arm == "left_arm" else [started, committed]
        events += [event("reached", goal_id, plan.trajectory.end_time, arm)]
    for e in events:
        rec.on_event(e)
    end = max(t.end_time for t in trajectories.values()) + 0.2
    history = {arm: [(t, traj.sample(t)) for t in np.arange(100.0 + (RIGHT_OFFSET if arm == "right_arm" else 0.0),
                                                                end, LEFT_PERIOD)]
               for arm, traj in trajectories.items()}
    rec.on_safety(safety(end))
    rec.on_status(status(end, {a: "idle" for a in cell.arms}, reworks=1, reached=2, rejected=1, received=3))
    return rec, rec.record(s, end, history), trajectories


@pytest.fixture(scope="module")
def synthetic(cell):
    rec, record, _ = synthetic_record(cell)
    return rec, record


def test_a_fruit_without_expect_is_expected_reached():
    a, b, c = parse_scenario(SYNTHETIC, ARMS).fruit
    assert (a.expect, b.expect, c.expect) == ("reached", "reached", "rejected")


def test_the_recorder_keeps_outcomes_commits_refusals_and_make_way_from_the_events(synthetic):
    rec, r = synthetic
    assert {g: o["outcome"] for g, o in r["outcomes"].items()} == {11: "reached", 12: "reached", 13: "rejected"}
    assert r["outcomes"][13]["reason"] == "no arm can reach the pose (...)"
    assert r["outcomes"][13]["reason_code"] == "unreachable" and r["outcomes"][13]["arm"] == "right_arm"
    assert rec.finished(IDS) and not rec.finished([11, 14])
    assert [(c["goal_id"], c["arm"], c["reworks"]) for c in r["commits"]] == [(11, "left_arm", 0), (12, "right_arm", 1)]
    assert r["commits"][0]["start"] == pytest.approx(0.4) and r["commits"][0]["started"] == pytest.approx(0.4)
    assert r["commits"][0]["planning_started"] == pytest.approx(0.3 - 0.02)
    assert r["commits"][1]["reworked"] == [[0.0, 1.0]] and r["commits"][1]["started"] == pytest.approx(0.5)
    assert r["refusals"][1] == {"goal_id": 12, "arm": "right_arm", "event": "refused", "reason_code": "commit_conflict",
                                "reason": "the plan conflicts with what was committed", "t": pytest.approx(0.1)}
    assert [x["goal_id"] for x in r["refusals"]] == [13, 12]
    assert r["make_way"] == [{"arm": "left_arm", "for_goal": 12, "t": pytest.approx(0.2)}]
    assert r["counters"]["reached"] == 2 and r["reworks"] == 1
    js = r["joint_states"]["right_arm"]
    assert len(js["t"]) == len(js["q"]) > 10 and js["t"][0] == pytest.approx(RIGHT_OFFSET) and len(js["q"][0]) == 6
    lines = rec.take_lines()
    assert any("right_arm takes b (goal 12, attempt 2)" in line and "1 rework(s)" in line for line in lines)
    assert any("c REJECTED (right_arm tried last): no arm can reach" in line for line in lines)
    assert any("b refused (right_arm, commit_conflict)" in line for line in lines)
    assert any("left_arm makes way for b" in line for line in lines)
    assert not any("goal 99" in line or "goal 0" in line for line in lines)
    assert rec.take_lines() == []


def test_the_recorder_refuses_what_cannot_happen(cell):
    rec = Recorder(cell.arms, t0=0.0)
    f = parse_scenario(SYNTHETIC, cell.arms).fruit[0]
    rec.add_goal(1, f)
    with pytest.raises(ValueError, match="added twice"):
        rec.add_goal(1, f)
    rec.on_event(event("reached", 1, 1.0, "left_arm"))
    with pytest.raises(ValueError, match="second outcome: discarded after reached"):
        rec.on_event(event("discarded", 1, 2.0, "left_arm"))


def test_the_progress_line_says_what_each_arm_does(cell):
    s = parse_scenario(SYNTHETIC, cell.arms)
    rec = Recorder(cell.arms, t0=10.0)
    rec.add_goal(4, s.fruit[0])
    rec.add_goal(5, s.fruit[1])
    rec.on_event(event("committed", 4, 11.0, "left_arm", 11.2, 13.0))
    rec.on_event(event("committed", 0, 11.0, "right_arm", 11.1, 12.0))
    rec.on_status(status(11.5, {"left_arm": "moving", "right_arm": "moving"}, reworks=7))
    line = rec.progress_line(11.5)
    assert line.startswith("[   1.5 s] 0/2 goals done, 0 queued; left_arm moving a; right_arm moving home; 7 reworks")
    assert line.endswith("no safety status yet")
    rec.on_event(event("reached", 4, 13.0, "left_arm"))
    rec.on_status(status(13.1, {"left_arm": "idle", "right_arm": "planning"}))
    rec.on_safety(safety(13.1, collisions=1, last="left_tool0 / right_tool0 at 13.0", min_ever=-0.01))
    assert "1/2 goals done, 0 queued; left_arm idle; right_arm planning; 0 reworks; 1 collisions" in \
        rec.progress_line(13.1)
    assert any("COLLISION seen by the safety monitor (1 so far)" in line for line in rec.take_lines())


def test_arm_distances_pair_the_arms_at_the_same_instant(cell):
    """The right arm's samples fall between the left arm's: at a left arm stamp the right arm is where the
    midpoint of its two neighbouring samples puts it (linear interpolation), not where its last message did."""
    _, r, trajectories = synthetic_record(cell)
    js = r["joint_states"]
    times, d = arm_distances(cell, js)
    left_t, right_t = np.array(js["left_arm"]["t"]), np.array(js["right_arm"]["t"])
    assert times[0] == pytest.approx(right_t[0]) and times[-1] <= min(left_t[-1], right_t[-1]) + 1e-9
    np.testing.assert_allclose(times, np.unique(np.concatenate([left_t, right_t]))[1:len(times) + 1])
    for k in (20, 21, 30):  # left arm stamps inside the motion
        i = int(np.searchsorted(times, left_t[k]))
        q = cell.home.copy()
        q[cell.arm_slice("left_arm")] = js["left_arm"]["q"][k]
        q[cell.arm_slice("right_arm")] = (np.array(js["right_arm"]["q"][k - 1]) + js["right_arm"]["q"][k]) / 2
        assert d[i] == pytest.approx(cell.clearance(q)["arm_arm"], abs=1e-9)
    assert np.all(d > 0)
    states = arm_states(js, cell.arms, np.array([right_t[3]]))
    np.testing.assert_allclose(states["right_arm"][0], js["right_arm"]["q"][3])  # a sample's own instant: itself


def test_the_report_of_a_clean_run(cell, synthetic):
    _, r = synthetic
    _, d = arm_distances(cell, r["joint_states"])
    report = build_report(r, d)
    assert report["success"], report["problems"]
    goals = {g["fruit"]: g for g in report["goals"]}
    assert goals["b"]["arm"] == "right_arm" and goals["b"]["outcome"] == "reached" and goals["b"]["as_expected"]
    assert goals["b"]["goal_id"] == 12 and goals["b"]["attempt"] == 2
    assert goals["b"]["reworks"] == 1 and goals["b"]["reworked_s"] == pytest.approx(1.0)
    assert goals["b"]["planning_ms"] == pytest.approx(20.0) and goals["b"]["refused"] == 1
    assert goals["b"]["refusal_reasons"] == ["commit_conflict: the plan conflicts with what was committed"]
    assert goals["a"]["waited_s"] == pytest.approx(0.1)  # from the end of planning (its commit) to its start
    assert goals["a"]["executed_s"] == pytest.approx(r["commits"][0]["end"] - r["commits"][0]["start"])
    assert goals["c"]["outcome"] == "rejected" and goals["c"]["arm"] == "" and goals["c"]["executed_s"] is None
    t = report["totals"]
    assert t["outcomes"]["reached"] == 2 and t["outcomes"]["rejected"] == 1 and t["reworks"] == 1
    assert t["min_arm_arm_distance"] == pytest.approx(float(np.min(d))) and t["collisions"] == 0
    assert t["refused_attempts"] == 2 and t["make_way_moves"] == 1
    assert t["refusals_by_reason"] == {"unreachable": 1, "commit_conflict": 1}
    assert report["per_arm"]["left_arm"]["reached"] == 1 and report["per_arm"]["left_arm"]["commits"] == 1
    text = json.dumps(json_ready(report))  # strict JSON: no NaN or infinity
    assert "Infinity" not in text and "NaN" not in text
    md = report_markdown(report)
    assert "| b | 12 | right_arm | reached |" in md and "timeline.png" in md and "cell.gif" in md
    assert "- 1 × commit_conflict" in md
    summary = summary_table(report, "/somewhere/demo_output")
    assert summary.splitlines()[-1] == "Report and pictures: /somewhere/demo_output" and "Result: success" in summary


def test_a_discarded_fruit_without_expect_fails_the_run(cell, synthetic):
    _, r = synthetic
    _, d = arm_distances(cell, r["joint_states"])
    assert r["fruit"][0]["name"] == "a" and r["fruit"][0]["expect"] == "reached"  # the file gives a no expect
    for outcome in ("discarded", "expired", "cleared"):
        bad = dict(r, outcomes={**r["outcomes"], 11: dict(r["outcomes"][11], outcome=outcome, reason="why")})
        report = build_report(bad, d)
        assert not report["success"] and report["problems"] == [f"a: expected reached, got {outcome} (why)"]
        assert f"{outcome} (!)" in report_markdown(report) and "Result: FAILED: a: expected reached" in \
            summary_table(report, "out")


def test_the_report_fails_a_run_with_a_collision_a_surprise_or_a_cell_failure(cell, synthetic):
    _, r = synthetic
    _, d = arm_distances(cell, r["joint_states"])
    bad = dict(r, safety=dict(r["safety"], collisions=2, last_collision="left_tool0 / right_tool0 at 3.2"),
               outcomes={**r["outcomes"], 12: dict(r["outcomes"][12], outcome="discarded", reason="retries")},
               failure="the commander stopped publishing its status")
    report = build_report(bad, np.concatenate([d, [-0.01]]))
    assert not report["success"]
    problems = "\n".join(report["problems"])
    assert "the commander stopped" in problems and "2 collision(s)" in problems
    assert "b: expected reached, got discarded (retries)" in problems and "1 recorded joint states" in problems
    assert "FAILED" in summary_table(report, "out")
    unfinished = build_report(dict(r, outcomes={11: r["outcomes"][11]}), d)
    assert [g["outcome"] for g in unfinished["goals"]] == ["reached", "unfinished", "unfinished"]
    assert not unfinished["success"]
    assert build_report(dict(r, safety=None), d)["problems"] == ["no status from the safety monitor"]


def test_a_stopped_motion_ends_where_the_next_motion_started():
    commits = [{"arm": "a", "planning_started": 1.0, "planning_time": 0.1, "start": 1.2, "end": 5.0, "started": 1.2},
               {"arm": "a", "planning_started": 3.0, "planning_time": 0.1, "start": 3.2, "end": 4.0, "started": 3.2},
               {"arm": "a", "planning_started": 6.0, "planning_time": 0.1, "start": 6.5, "end": 8.0, "started": None},
               # planned while the one before still moved (pipelining): ready when that one ended
               {"arm": "a", "planning_started": 6.6, "planning_time": 0.1, "start": 9.0, "end": 10.0, "started": 9.0},
               {"arm": "b", "planning_started": 0.0, "planning_time": 0.1, "start": 0.2, "end": 9.0, "started": 0.2}]
    out = executed_commits({"commits": commits}, "a")
    assert [(c["start"], c["end"]) for c in out] == [(1.2, 3.2), (3.2, 4.0), (6.5, 6.5), (9.0, 10.0)]
    assert [c["ready"] for c in out] == [pytest.approx(1.1), 3.2, 6.1, pytest.approx(6.7)]
    assert waited(out[1]) == 0.0 and waited(out[3]) == pytest.approx(2.3)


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
    render_animation(cell, r, str(tmp_path / "cell.gif"), max_frames=8, size=(3.0, 2.4), dpi=60)  # ~2 s: 11 at 0.2 s
    with Image.open(tmp_path / "timeline.png") as png:
        assert png.format == "PNG" and png.size[0] > 500
        _not_blank(png)
    with Image.open(tmp_path / "cell.gif") as gif:
        assert gif.format == "GIF" and gif.size == (180, 144) and gif.n_frames == 8
        first = _not_blank(gif).copy()
        gif.seek(gif.n_frames - 1)
        last = _not_blank(gif)
        assert ImageChops.difference(first, last).getbbox() is not None  # the arms moved


def test_an_animation_needs_joint_states(cell, synthetic, tmp_path):
    _, r = synthetic
    with pytest.raises(ValueError, match="no joint states"):
        render_animation(cell, dict(r, joint_states={}), str(tmp_path / "x.gif"))


# ---- end to end ----------------------------------------------------------------------------------------------------
def demo_failure(proc, out):
    """What a failed demo run said: the start and the end of its output, and the end of the commander's log (kept
    in the output directory), for the reader of a failure on a machine whose temporary files are gone."""
    text = proc.stdout if len(proc.stdout) <= 6000 else proc.stdout[:3000] + "\n[...]\n" + proc.stdout[-3000:]
    log = out / "commander.log"
    tail = log.read_text(errors="replace")[-4000:] if log.exists() else "(no commander log)"
    return f"{text}{proc.stderr[-3000:]}\n--- the end of commander.log ---\n{tail}"


def test_scripts_demo_harvests_the_small_scenario(tmp_path):
    """The whole cell (private master) on config/scenarios/test_small.yaml: the three reachable fruit reached, the
    fourth rejected at once, no collision, the report and both pictures written, nothing left running."""
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "demo"), "--scenario",
                           str(SCENARIOS / "test_small.yaml"), "--output", str(out)],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, demo_failure(proc, out)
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


def test_the_small_scenario_is_harvested_with_the_real_arm_margins(tmp_path):
    """config/two_arms_real.yaml (what two_arms.launch sim:=false starts with: 5 mm padding, 0.1 s time margin) with
    the simulated arms: the same outcomes, and the commander plans with those margins."""
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "demo"), "--scenario",
                           str(SCENARIOS / "test_small.yaml"), "--output", str(out),
                           "--config", str(ROOT / "config" / "two_arms_real.yaml")],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, demo_failure(proc, out)
    report = json.loads((out / "report.json").read_text())
    outcomes = {g["fruit"]: g["outcome"] for g in report["goals"]}
    assert outcomes == {"left_side": "reached", "right_side": "reached", "middle": "reached", "too_far": "rejected"}
    assert report["success"] and report["totals"]["collisions"] == 0
    assert "time margin 0.1 s" in (out / "commander.log").read_text().splitlines()[0]

"""The pure parts of bench/throughput_benchmark: moving intervals from joint states, when an arm had work, the idle
gaps with work between its motions, utilisation, the counts from events and from f23621c's log, and the scenario
reader. Synthetic data with answers known by construction. (Running the cells is the benchmark's job.)"""

import os
import sys

import numpy as np
import pytest

BENCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "bench")
sys.path.insert(0, BENCH)
import throughput_metrics as tm  # noqa: E402  (bench/ is not a package)
import throughput_scenario as ts  # noqa: E402

DT = 0.008  # 125 Hz, the sim controllers' rate


def two_moves():
    """Joint states at 125 Hz for 0..4 s: at rest, one joint moving linearly over [1, 2] s and again over [2.5, 3] s,
    other joints still; rest jitter of 2e-6 rad (below the threshold) throughout."""
    t = np.arange(0, 501) * DT
    q1 = np.clip(t - 1.0, 0.0, 1.0) + np.clip(t - 2.5, 0.0, 0.5)
    jitter = 2e-6 * (np.arange(len(t)) % 2)
    return t, np.column_stack([q1 + jitter, jitter, np.zeros_like(t)])


def test_moving_intervals_are_where_a_joint_changed_by_more_than_the_threshold():
    t, q = two_moves()
    moving = tm.moving_intervals(t, q)
    assert len(moving) == 2
    # Exactly the sample pairs whose change exceeds 1e-5: from the last stamp at rest to the first at the end.
    assert moving[0] == pytest.approx((1.0, 2.0), abs=DT) and moving[1] == pytest.approx((2.5, 3.0), abs=DT)
    assert tm.total(moving) == pytest.approx(1.5, abs=2 * DT)


def test_an_arm_that_only_jitters_below_the_threshold_does_not_move():
    t = np.arange(0, 100) * DT
    assert tm.moving_intervals(t, np.column_stack([4e-6 * np.sin(t * 50), np.zeros_like(t)])) == []
    assert tm.moving_intervals([0.0], [[1.0]]) == []


def test_bridge_closes_only_the_stops_shorter_than_the_limit():
    merged, closed = tm.bridge([(0.0, 1.0), (1.016, 2.0), (2.5, 3.0), (3.01, 3.5)], 0.025)
    assert merged == [(0.0, 2.0), (2.5, 3.5)] and closed == 2
    assert tm.bridge([], 0.025) == ([], 0)


def test_has_work_counts_own_and_any_arm_goals_in_the_queue_and_working_states():
    assert not tm.has_work("left_arm", "idle", "", ["right_arm"])
    assert tm.has_work("left_arm", "idle", "", ["right_arm", ""])
    assert tm.has_work("left_arm", "idle", "", ["left_arm"])
    assert tm.has_work("left_arm", "idle", "goal 3 (priority 0, any arm)", [])
    for status in ("planning", "waiting", "moving"):
        assert tm.has_work("right_arm", status, "", [])
    assert not tm.has_work("right_arm", "unavailable", "", [])


def test_step_intervals_hold_each_sample_until_the_next():
    samples = [(0.0, False), (0.5, True), (0.6, True), (1.0, False), (1.5, True)]
    assert tm.step_intervals(samples, 2.0) == [(0.5, 1.0), (1.5, 2.0)]
    assert tm.step_intervals([], 1.0) == []


def test_intersect_and_clip():
    assert tm.intersect([(0, 2), (3, 5)], [(1, 4)]) == [(1, 2), (3, 4)]
    assert tm.intersect([(0, 1)], [(1, 2)]) == []
    assert tm.clip([(0, 2), (3, 5)], 1, 4) == [(1, 2), (3, 4)]
    assert tm.clip([(0, 2)], 3, 3) == []


def test_idle_gaps_count_only_the_time_with_work_and_leave_out_gaps_without():
    moving = [(1.0, 2.0), (2.5, 3.0), (4.0, 4.5)]
    work = [(0.5, 2.2), (3.8, 4.5)]
    # gap 2.0-2.5: work until 2.2 -> 0.2 s; gap 3.0-4.0: work from 3.8 -> 0.2 s
    assert tm.idle_gaps_with_work(moving, work) == pytest.approx([0.2, 0.2])
    assert tm.idle_gaps_with_work(moving, [(0.0, 1.0)]) == []
    assert tm.idle_gaps_with_work([(0.0, 1.0)], [(0.0, 5.0)]) == []


def test_utilisation_of_the_makespan_and_of_the_time_with_work():
    t, q = two_moves()
    moving = tm.moving_intervals(t, q)
    assert tm.utilisation(moving, 0.0, 3.0) == pytest.approx(1.5 / 3.0, abs=0.01)
    # Work over [0.5, 2.8]: moving within it is [1, 2] and [2.5, 2.8] = 1.3 s of 2.3 s.
    assert tm.utilisation_with_work(moving, [(0.5, 2.8)]) == pytest.approx(1.3 / 2.3, abs=0.01)
    assert np.isnan(tm.utilisation_with_work(moving, []))
    assert np.isnan(tm.utilisation(moving, 1.0, 1.0))


def test_counts_from_events():
    events = [{"goal_id": 5, "event": "refused"}, {"goal_id": 5, "event": "refused"},
              {"goal_id": 9, "event": "refused"},  # another run's goal
              {"goal_id": 6, "event": "make_way"}, {"goal_id": 0, "event": "committed"},
              {"goal_id": 6, "event": "committed"}, {"goal_id": 0, "event": "reached"}]
    assert tm.event_counts(events, 5, 8) == (2, 1, 1)


def test_counts_from_the_baseline_commander_log():
    lines = ["11:00:01 WARN  [commander] goal 3: another arm committed first",
             "11:00:01 INFO  [commander] goal 4: right_arm cannot reach it (unreachable); left to the other arms",
             "11:00:02 WARN  [commander] goal 4: execution failed: stopped",
             "11:00:02 INFO  [commander] goal 4 for left_arm: asking the idle right_arm to make way (go home)",
             "11:00:02 INFO  [commander] right_arm: making way, home in 1.20 s",
             "11:00:03 WARN  [commander] left_arm: making way failed: stopped",
             "11:00:04 WARN  [commander] goal 1 (priority 0, any arm): discarded (no retries left)",
             "11:00:05 WARN  [commander] goal 12: another arm committed first"]
    assert tm.log_counts(lines, 3, 10) == (2, 1)


def rotate(quaternion, v):
    """v rotated by the unit quaternion (x, y, z, w): v + 2w (u x v) + 2 u x (u x v)."""
    u, w = np.asarray(quaternion[:3]), quaternion[3]
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


def test_scenarios_parse_with_poses_that_match_their_rpy():
    for name in ("harvest.yaml", "row30.yaml"):
        sc = ts.load_scenario(os.path.join(BENCH, "..", "config", "scenarios", name), ["left_arm", "right_arm"])
        assert sum(len(w) for w in ts.waves(sc)) == len(sc["fruit"])
        for f in sc["fruit"]:
            assert f["pose"][:3] == list(f["matrix"][:3, 3])
            for axis in np.eye(3):
                assert rotate(f["pose"][3:], axis) == pytest.approx(f["matrix"][:3, :3] @ axis, abs=1e-9)
    harvest = ts.load_scenario(os.path.join(BENCH, "..", "config", "scenarios", "harvest.yaml"),
                               ["left_arm", "right_arm"])
    assert [len(w) for w in ts.waves(harvest)] == [1, 1, 1, 1, 1, 1, 19]


@pytest.mark.parametrize("text, where", [
    ("name: x\nfruit: []\n", "fruit"),
    ("name: x\nfruit: [{name: a, xyz: [0, 0], rpy: [0, 0, 0]}]\n", "fruit[0].xyz"),
    ("name: x\nfruit: [{name: a, xyz: [0, 0, 0], rpy: [0, 0, 0], assign_to: middle_arm}]\n", "fruit[0].assign_to"),
    ("name: x\nfruit: [{name: a, xyz: [0, 0, 0], rpy: [0, 0, 0], colour: red}]\n", "colour"),
    ("name: x\ncanopy: [{name: c, type: box, radius: 1, xyz: [0, 0, 0]}]\nfruit: [{name: a, xyz: [0, 0, 0], "
     "rpy: [0, 0, 0]}]\n", "canopy[0]"),
])
def test_bad_scenarios_name_what_is_wrong(text, where):
    with pytest.raises(ts.ScenarioError, match=__import__("re").escape(where)):
        ts.parse_scenario(text, ["left_arm", "right_arm"])

"""The pure parts of bench/cell_run.py, shared by the e2e benchmark and the soak: accounting for every goal's
outcome, growth over a run, what a run's goal events say. (Running a cell is the benchmarks' job, too slow here.)"""

import os
import sys
import types

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "bench"))
import cell_run  # noqa: E402  (bench/ is not a package)
from cell_poses import L_FRONT, R_INTO_L_FRONT  # noqa: E402


def counters(received, **outcomes):
    return {"received": received, **{k: outcomes.get(k, 0) for k in cell_run.OUTCOMES}}


def event(goal_id, kind, code="", reason="", planning_time=0.0, estimate=0.0, reworks=0, arm="left_arm"):
    return {"id": goal_id, "event": kind, "arm": arm, "attempt": 1, "code": code, "reason": reason,
            "planning_time": planning_time, "estimate": estimate, "reworks": reworks, "stamp": 0.0}


def finals(ids, kind="reached"):
    return [event(i, "received") for i in ids] + [event(i, kind) for i in ids]


def test_every_goal_with_one_outcome_is_accounted_for():
    events = finals(range(11, 14)) + finals([14], "discarded") + finals([15], "rejected")
    acct = cell_run.accounting(list(range(11, 16)), counters(5, reached=3, discarded=1, rejected=1), events, 0)
    assert acct == {"ok": True, "problems": [], "missing": [], "several": []}


def test_a_goal_without_a_final_event_is_missing():
    acct = cell_run.accounting([1, 2, 3], counters(3, reached=3), finals([1, 3]) + [event(2, "received")], 0)
    assert not acct["ok"] and acct["missing"] == [2]


def test_a_goal_with_two_final_events_is_reported():
    acct = cell_run.accounting([1, 2, 3], counters(3, reached=3), finals([1, 2, 3]) + [event(2, "discarded")], 0)
    assert not acct["ok"] and acct["several"] == [2]


def test_an_id_answered_twice_is_reported():
    acct = cell_run.accounting([1, 1], counters(2, reached=2), finals([1]), 0)
    assert not acct["ok"] and any("answered twice" in p for p in acct["problems"])


@pytest.mark.parametrize("sent, count, left, problem", [
    (4, counters(3, reached=3), 0, "received 3 of 4"),            # a goal lost on the way
    (3, counters(3, reached=2), 0, "add up to 2, not the 3"),     # an outcome never counted
    (3, counters(3, reached=3, expired=1), 0, "add up to 4"),     # a goal counted twice
    (3, counters(3, reached=3), 2, "2 goals left in the queue"),
])
def test_counters_that_do_not_add_up_fail(sent, count, left, problem):
    ids = list(range(1, sent + 1))
    acct = cell_run.accounting(ids, count, finals(ids), left)
    assert not acct["ok"]
    assert any(problem in p for p in acct["problems"])


def test_trend_of_a_flat_series():
    t = cell_run.trend(list(range(8)), [5.0] * 8)
    assert t["first_quarter_median"] == t["last_quarter_median"] == 5.0
    assert t["change"] == 0.0 and t["ratio"] == 1.0 and t["slope"] == pytest.approx(0.0)


def test_trend_compares_the_first_and_last_quarter_and_fits_a_slope():
    t = cell_run.trend([0, 1, 2, 3, 4, 5, 6, 7], [10, 12, 14, 16, 18, 20, 22, 24])
    assert t["points"] == 8
    assert t["first_quarter_median"] == 11 and t["last_quarter_median"] == 23
    assert t["change"] == 12 and t["ratio"] == pytest.approx(23 / 11)
    assert t["slope"] == pytest.approx(2.0)


def test_trend_needs_a_point_per_quarter():
    assert cell_run.trend([0, 1, 2], [1.0, 2.0, 3.0]) is None


def growth(rss, latency):
    return cell_run.growth_verdict(cell_run.trend(list(range(len(rss))), rss) if rss else None,
                                   cell_run.trend(list(range(len(latency))), latency) if latency else None,
                                   max_rss_growth_mb=20.0, max_latency_ratio=2.0)


def test_no_growth_passes_and_noise_within_the_limits_too():
    assert growth([100, 101, 100, 102, 101, 103, 102, 104], [3, 4, 3, 5, 4, 6, 5, 7]) == \
        {"memory": True, "latency": True, "ok": True}


def test_memory_growing_by_the_limit_fails():
    assert growth([100, 100, 105, 110, 115, 120, 120, 120], [3] * 8) == {"memory": False, "latency": True, "ok": False}


def test_latency_doubling_fails():
    assert growth([100] * 8, [3, 3, 4, 4, 5, 5, 6, 6]) == {"memory": True, "latency": False, "ok": False}


def test_too_few_points_are_not_judged_but_a_failure_still_fails():
    assert growth([100] * 8, [3, 3]) == {"memory": True, "latency": None, "ok": None}
    assert growth([100, 100, 130, 130], [3]) == {"memory": False, "latency": None, "ok": False}


def test_analyse_reads_latency_reworks_misses_and_failures_from_the_events():
    events = [
        event(3, "planned", planning_time=0.0025, estimate=0.05),
        event(3, "committed", planning_time=0.0025, estimate=0.05),
        event(4, "planned", planning_time=0.060, estimate=0.050),
        event(4, "refused", "overrun", "planning took 0.010 s longer than estimated", 0.060, 0.050),
        event(5, "refused", "rework_failed", "rework failed: no path", 0.008, 0.01, reworks=1, arm="right_arm"),
        event(5, "refused", "rework_failed", "no time left for a rework", 0.001, 0.01, arm="right_arm"),
        event(5, "planned", planning_time=0.012, estimate=0.02, reworks=1, arm="right_arm"),
        event(5, "committed", planning_time=0.012, estimate=0.02, reworks=1, arm="right_arm"),
        event(5, "failed", "stopped", "execution failed: stopped", arm="right_arm"),
        event(6, "refused", "goal_blocked", "collides with where left_arm will rest", arm="right_arm"),
        event(6, "discarded", "goal_blocked", "collides with where left_arm will rest", arm="right_arm"),
        event(7, "planned", planning_time=0.030, estimate=0.020),  # overran, committed with a later start
        event(7, "committed", "overrun", "planning took 0.010 s longer than estimated: it starts later", 0.030, 0.020),
    ]
    events[1].update(start_time=100.5, end_time=102.0)  # goal 3's motion, 1.5 s
    events[7].update(start_time=101.0, end_time=103.25, inner_rests=1, waits=0)  # goal 5's, 2.25 s, stopping once
    events += [dict(event(3, "reached"), stamp=102.1), dict(event(5, "reached", arm="right_arm"), stamp=103.5)]
    run = {"events": events, "counters": counters(4, reached=2, discarded=1), "wall_s": 60.0, "t0": 100.0}
    x = cell_run.analyse(run)
    assert x["moving_s"] == pytest.approx({"left_arm": 1.5, "right_arm": 2.25})
    assert x["motions_with_inner_rests"] == x["motions_stopping_not_to_wait"] == 1
    assert x["last_reached_s"] == pytest.approx({"left_arm": 2.1, "right_arm": 3.5})
    assert x["latencies_ms"] == pytest.approx([2.5, 12.0, 30.0]) and x["median_ms"] == pytest.approx(12.0)
    assert x["per_arm_median_ms"] == pytest.approx({"left_arm": 16.25, "right_arm": 12.0})
    assert (x["planned_attempts"], x["reworked_plans"], x["reworks_total"]) == (3, 1, 1)
    assert x["planning_attempts"] == 7  # 3 committed + 4 refused
    assert (x["failed_rework_attempts"], x["no_time_for_rework_attempts"], x["rework_ran_attempts"]) == (1, 1, 2)
    assert (x["estimate_judged"], x["estimate_misses"], x["goals_with_a_miss"]) == (4, 2, 2)
    assert x["estimate_met"] == pytest.approx(2 / 4) and x["overruns_s"] == pytest.approx([0.010, 0.010])
    assert {k: v[0] for k, v in x["retry_reasons"].items()} == {"rework_failed": 2, "overrun": 1, "stopped": 1,
                                                                "goal_blocked": 1}
    assert list(x["retry_reasons"])[0] == "rework_failed"  # the most frequent first, with an example reason
    assert x["not_reached"] == {"discarded: goal_blocked": [1, "collides with where left_arm will rest"]}
    assert x["reached_per_min"] == pytest.approx(2.0)


def test_inner_rests_tell_a_wait_from_a_stop_at_a_corner():
    def point(q, v=0.0):
        return types.SimpleNamespace(positions=(q, 0.0), velocities=(v, 0.0), accelerations=(0.0, 0.0))
    # rest, move, rest at 1 (a corner), move, rest at 2 held (a wait: the same positions at rest twice), move, rest
    points = [point(0.0), point(0.5, 1.0), point(1.0), point(1.5, 1.0), point(2.0), point(2.0), point(2.5, 1.0),
              point(3.0)]
    assert cell_run.inner_rests(points) == {"inner_rests": 3, "waits": 2}


def test_rss_of_this_process_and_of_none():
    assert cell_run.read_rss_mb(os.getpid()) > 1.0
    assert cell_run.read_rss_mb(2 ** 30) is None



H = np.array([0.0, -np.pi / 2, 0.0, 0.0, 0.0, 0.0])


def recorded(trajectory, until):
    """Joint states of a trajectory every 10 ms, up to `until`, as the run's result holds them."""
    stamps = np.arange(0.0, until, 0.01)
    return [stamps.tolist(), [trajectory.sample(t).tolist() for t in stamps]]


@pytest.fixture(scope="module")
def cell():
    from multi_arm_planner import Cell
    return Cell.load()


def test_wait_then_go_waits_until_the_other_arm_has_passed(cell):
    straight = cell.time_parameterize("right_arm", np.array([H, R_INTO_L_FRONT]))
    committed = {"arm": "right_arm", "q_start": H.tolist(), "q_end": R_INTO_L_FRONT.tolist(), "start_time": 0.0,
                 "end_time": 10.0}
    # The left arm at home: nothing to wait for.
    home = cell.time_parameterize("left_arm", np.array([H, H + 1e-9]))
    assert cell_run.wait_then_go(cell, committed, {"left_arm": recorded(home, 12.0)}, {"left_arm": 12.0}) == \
        pytest.approx(straight.duration)
    # The left arm to L_FRONT and back: going at once meets it, the alternative goes later and is free (checked
    # here every 5 ms against the left arm's trajectory itself, not its recorded states).
    there_and_back = cell.time_parameterize("left_arm", np.array([H, L_FRONT, H]))
    joints = {"left_arm": recorded(there_and_back, 12.0)}
    arrival = cell_run.wait_then_go(cell, committed, joints, {"left_arm": there_and_back.end_time})
    assert straight.duration + 0.05 <= arrival <= there_and_back.duration + straight.duration + 0.05

    def free(moves_at):
        straight.start_time = moves_at
        times = np.arange(0.0, 10.0, 0.005)
        return all(cell.check_many([np.r_[there_and_back.sample(t), straight.sample(t)] for t in times]))
    assert not free(0.0) and free(arrival - straight.duration)
    # Known only as far as L_FRONT when the plan was made (its way back came later): no wait helps.
    at_l_front = there_and_back.times[there_and_back.rest_points()[1]]
    assert cell_run.wait_then_go(cell, committed, joints, {"left_arm": at_l_front}) is None


def test_a_failed_rework_is_replayed_against_the_other_arm_as_it_really_moved(cell):
    # The left arm moved home -> L_FRONT (committed at 0 s, its joint states recorded); two right-arm attempts that
    # began at 0.2 s were refused with a failed Rework. Replayed: the goal at the left arm's tool where it then rests
    # has no plan (each of its IK solutions touches the left arm there), the other one has.
    to_front = cell.time_parameterize("left_arm", np.array([H, L_FRONT]))
    motion = {"event": "committed", "arm": "left_arm", "stamp": 0.0, "start_time": 0.0, "end_time": to_front.end_time,
              "q_start": H.tolist(), "q_end": L_FRONT.tolist()}
    blocked = cell.fk("left_arm", L_FRONT)
    solutions = cell.ik("right_arm", blocked)

    def with_left_there(q):
        full = cell.home.copy()
        full[cell.arm_slice("left_arm")], full[cell.arm_slice("right_arm")] = L_FRONT, q
        return full
    assert solutions and not any(cell.check(with_left_there(q)) for q in solutions)
    free = cell.fk("right_arm", np.array([0.3, -1.2, 1.0, -0.8, 1.2, 0.0]))
    refused = [dict(event(i, "refused", "rework_failed", planning_time=0.05, reworks=1, arm="right_arm"), stamp=0.25)
               for i in (1, 2)]
    run = {"events": refused, "motions": [motion], "arms": ["left_arm", "right_arm"],
           "joints": {"left_arm": recorded(to_front, to_front.end_time + 1.0)}}
    replays = cell_run.replay_failed_reworks(cell, run, {1: blocked, 2: free}, budget=0.5)
    assert [(i, found, error) for i, found, _, error in replays] == [(1, False, "goal_blocked"), (2, True, "")]

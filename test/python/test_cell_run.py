"""The pure parts of bench/cell_run.py, shared by the e2e benchmark and the soak: accounting for every goal's
outcome, growth over a run, the commander's log lines. (Running a cell is the benchmarks' job, too slow here.)"""

import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "bench"))
import cell_run  # noqa: E402  (bench/ is not a package)


def counters(received, **outcomes):
    return {"received": received, **{k: outcomes.get(k, 0) for k in cell_run.OUTCOMES}}


def entries(ids):
    return {str(i): ["left_arm", "reached", ""] for i in ids}


def test_every_goal_with_one_outcome_is_accounted_for():
    acct = cell_run.accounting(5, 10, counters(5, reached=3, discarded=1, rejected=1), entries(range(11, 16)), {}, 0)
    assert acct == {"ok": True, "problems": [], "missing": [], "several": []}


def test_a_goal_without_an_outcome_entry_is_missing():
    acct = cell_run.accounting(3, 0, counters(3, reached=3), entries([1, 3]), {}, 0)
    assert not acct["ok"] and acct["missing"] == [2]


def test_a_goal_with_two_outcome_entries_is_reported():
    several = {"2": ["2: discarded (x)", "2: reached"]}
    acct = cell_run.accounting(3, 0, counters(3, reached=3), entries([1, 2, 3]), several, 0)
    assert not acct["ok"] and acct["several"] == [2]


@pytest.mark.parametrize("sent, count, left, problem", [
    (4, counters(3, reached=3), 0, "received 3 of 4"),            # a goal lost on the way
    (3, counters(3, reached=2), 0, "add up to 2, not the 3"),     # an outcome never counted
    (3, counters(3, reached=3, expired=1), 0, "add up to 4"),     # a goal counted twice
    (3, counters(3, reached=3), 2, "2 goals left in the queue"),
])
def test_counters_that_do_not_add_up_fail(sent, count, left, problem):
    acct = cell_run.accounting(sent, 0, count, entries(range(1, sent + 1)), {}, left)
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


def test_parse_log_keeps_the_run_goals_lines_in_order():
    lines = [
        "10:00:00 INFO  [commander] left_arm: goal 3 planned in 2.5 ms, 0 rework(s), starts in 0.150 s",
        "10:00:00 INFO  [commander] right_arm: goal 9 planned in 1.0 ms, 0 rework(s), starts in 0.150 s",  # not ours
        "10:00:01 WARN  [commander] goal 4: planning took 0.010 s longer than estimated",
        "10:00:01 WARN  [commander] goal 5: rework failed: no collision-free timed path found within the 0.008 s "
        "budget (3 planner runs, horizon 2.0 s)",
        "10:00:02 INFO  [commander] right_arm: goal 5 planned in 12.0 ms, 1 rework(s), starts in 0.020 s",
        "10:00:02 INFO  [group_commander.left_arm] goal 3 sent",
    ]
    planned, misses, failed = cell_run.parse_log(lines, 3, 5)
    assert [(p["arm"], p["goal"], p["ms"], p["reworks"]) for p in planned] == [("left_arm", 3, 2.5, 0),
                                                                              ("right_arm", 5, 12.0, 1)]
    assert misses == [{"goal": 4, "overrun_s": 0.010}]
    assert [g for g, _ in failed] == [5] and failed[0][1].startswith("rework failed")


def test_generic_reasons_group_by_their_words():
    assert cell_run.generic("rework failed within the 0.008 s budget (3 runs)") == \
        cell_run.generic("rework failed within the 0.011 s budget (5 runs)")
    assert "left_arm" in cell_run.generic("collides with where left_arm will rest")


def test_rss_of_this_process_and_of_none():
    assert cell_run.read_rss_mb(os.getpid()) > 1.0
    assert cell_run.read_rss_mb(2 ** 30) is None

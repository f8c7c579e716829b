"""The Commander's queue: priority order (0 to 255), retries with priority decay, discard, clear, expiry, capacity."""

import time

from multi_arm_planner.goal_queue import GoalQueue


def goal(q, priority, assign="", t=0.0):
    return q.new_goal(pose=None, assign_to=assign, priority=priority, now=t)


def test_higher_priority_first_and_first_come_among_equals():
    q = GoalQueue()
    a, b, c, d = goal(q, 1), goal(q, 5), goal(q, 1), goal(q, 5)
    for g in (a, b, c, d):
        assert q.put(g)
    order = [q.take(lambda g: True) for _ in range(4)]
    assert order == [b, d, a, c]
    assert q.take(lambda g: True) is None


def test_a_goal_for_a_busy_arm_does_not_block_others():
    q = GoalQueue()
    busy, free = goal(q, 9, "left_arm"), goal(q, 1, "")
    q.put(busy)
    q.put(free)
    assert q.take(lambda g: g.assign_to != "left_arm") is free
    assert q.snapshot() == [busy]


def test_retries_decay_priority_then_discard():
    q = GoalQueue(retries=2)
    g = goal(q, 1)
    q.put(g)
    seen = []
    while True:
        taken = q.take(lambda x: True)
        if taken is None:
            break
        seen.append((taken.priority, taken.retries))
        q.retry(taken, "no plan")
    # priority 1 with 2 retries, then priority 0 with 2 retries, then discarded
    assert seen == [(1, 2), (1, 1), (0, 2), (0, 1)]
    assert g.outcome == "discarded" and g.reason == "no plan"


def test_clear_and_expire_and_capacity():
    q = GoalQueue(capacity=2)
    a, b, c = goal(q, 1, t=0.0), goal(q, 1, t=5.0), goal(q, 1)
    assert q.put(a) and q.put(b)
    assert not q.put(c)  # full: the caller rejects it with a reason
    assert q.expire(now=6.0, timeout=3.0) == [a] and a.outcome == "expired"
    assert q.clear() == [b] and b.outcome == "cleared"
    assert len(q) == 0


def test_extreme_priorities_255_and_0_are_ordered():
    q = GoalQueue()
    low, high, low2 = goal(q, 0), goal(q, 255), goal(q, 0)
    for g in (low, high, low2):
        assert q.put(g)
    assert q.snapshot() == [high, low, low2]
    assert [q.take(lambda g: True) for _ in range(3)] == [high, low, low2]


def test_a_retried_goal_goes_behind_the_goals_of_its_new_priority():
    q = GoalQueue(retries=1)
    retried, waiting = goal(q, 1), goal(q, 0)
    q.put(retried)
    q.put(waiting)
    assert q.take(lambda g: True) is retried
    assert q.retry(retried, "no plan") and retried.priority == 0
    assert q.snapshot() == [waiting, retried]


def test_full_and_a_burst_at_capacity_stays_cheap():
    q = GoalQueue(capacity=1000)
    started = time.perf_counter()
    accepted = sum(q.put(goal(q, k % 256)) for k in range(10000))
    elapsed = time.perf_counter() - started
    assert accepted == 1000 and q.full() and len(q) == 1000
    assert elapsed < 2.0, f"10,000 puts took {elapsed:.2f} s"
    priorities = [g.priority for g in q.snapshot()]
    assert priorities == sorted(priorities, reverse=True)
    q.take(lambda g: True)
    assert not q.full()

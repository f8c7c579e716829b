"""What happens to goals, as typed records (ROS-free): the Commander emits one `GoalEvent` per thing that happens,
the DualCommander publishes each as a multi_arm_planner/GoalEvent message on dual_commander/events, and every
observer (the demo, the test suite, the benchmarks, rviz markers, the tests) reads those instead of log lines.

The event names and their meaning are those of msg/GoalEvent.msg."""

import dataclasses

RECEIVED, QUEUED, REJECTED, PLANNED, REFUSED = "received", "queued", "rejected", "planned", "refused"
COMMITTED, STARTED, REACHED, FAILED = "committed", "started", "reached", "failed"
DISCARDED, EXPIRED, CLEARED, MAKE_WAY, STOPPED = "discarded", "expired", "cleared", "make_way", "stopped"
LATE = "late"
EVENTS = (RECEIVED, QUEUED, REJECTED, PLANNED, REFUSED, COMMITTED, STARTED, REACHED, FAILED, DISCARDED, EXPIRED,
          CLEARED, MAKE_WAY, STOPPED, LATE)
# Every goal ends in exactly one of these.
OUTCOMES = (REACHED, REJECTED, DISCARDED, CLEARED, EXPIRED)


@dataclasses.dataclass
class GoalEvent:
    """One event. `goal` is the queue's Goal (None for an arm's make-way move, goal_id 0); `stamp` when it
    happened on the cell's clock; `trajectory` (a Trajectory) and `reworked` ([(start, end)] s after its start)
    only for `committed`; the rest as in msg/GoalEvent.msg."""
    event: str
    goal_id: int
    stamp: float
    goal: object = None
    arm: str = ""
    attempt: int = 0
    priority: int = 0
    reason_code: str = ""
    reason: str = ""
    planning_time: float = 0.0
    estimate: float = 0.0
    reworks: int = 0
    start_time: float = 0.0
    end_time: float = 0.0
    trajectory: object = None
    reworked: tuple = ()

    def __post_init__(self):
        if self.event not in EVENTS:
            raise ValueError(f"unknown goal event {self.event!r}")

    @property
    def final(self):
        return self.event in OUTCOMES

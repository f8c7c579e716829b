"""What the cell reported during a harvest, as plain data: the `Recorder` turns the commander's GoalEvents, its
status and the safety monitor's status into a record (the input of the report and the pictures) and into the live
progress lines. ROS-free: it reads the messages' fields only (multi_arm_planner/GoalEvent, DualCommanderStatus,
SafetyStatus, or anything with the same fields) and is fed from one thread (the run's)."""

from . import goal_events as ev


class Recorder:
    """Every time is in seconds after `t0` (the moment the first goal was sent, on the cell's clock). Goals are
    known by the ids the commander gave them (`add_goal` as each is sent); events of other goals are left out,
    apart from the make-way moves (goal id 0) of the arms."""

    def __init__(self, arms, t0, reworks_before=0):
        self.t0 = float(t0)
        self.arms = list(arms)
        self.goals = {}  # goal id -> Fruit
        self._reworks_before = int(reworks_before)
        self._lines = []
        self._outcomes = {}
        self._commits = []
        self._refusals = []
        self._make_way = []
        self._doing = {}  # arm -> the goal id of its committed motion (0: going home), until it ends
        self._started = {}  # (arm, start_time (secs, nsecs)) -> when that trajectory's `started` event came
        self._safety = None
        self._status = {"counters": {}, "reworks": 0, "queue": 0, "arms": {}}

    def add_goal(self, goal_id, fruit):
        """A goal sent for `fruit`; call it before feeding that goal's events."""
        if goal_id in self.goals:
            raise ValueError(f"goal {goal_id} was added twice")
        self.goals[int(goal_id)] = fruit

    def _say(self, t, text):
        self._lines.append(f"[{t:6.1f} s] {text}")

    def _fruit(self, goal_id):
        return self.goals[goal_id].name if goal_id in self.goals else f"goal {goal_id}"

    # --- what the cell says ---------------------------------------------------------------------------------
    def on_event(self, e):
        """One GoalEvent."""
        goal_id, kind, arm = int(e.goal_id), e.event, e.arm
        t = e.header.stamp.to_sec() - self.t0
        if kind == ev.STARTED:
            # Matched to its commit by arm and start time, not goal id: the watcher that reports the start can
            # report it before the commit's own event, without the goal (commander.Commander._started).
            self._started[(arm, _key(e.start_time))] = t
            return
        if kind == ev.LATE:
            self._late(e, t)
        if goal_id == 0:  # an arm's make-way move home
            if kind == ev.COMMITTED:
                self._doing[arm] = 0
            elif kind in (ev.REACHED, ev.FAILED):
                self._doing.pop(arm, None)
            return
        if goal_id not in self.goals:
            return
        fruit = self._fruit(goal_id)
        if kind in ev.OUTCOMES:
            if goal_id in self._outcomes:
                raise ValueError(f"goal {goal_id} has a second outcome: {kind} after "
                                 f"{self._outcomes[goal_id]['outcome']}")
            self._outcomes[goal_id] = {"arm": arm, "outcome": kind, "reason_code": e.reason_code, "reason": e.reason,
                                       "t": t}
            if self._doing.get(arm) == goal_id:
                del self._doing[arm]
            if kind == ev.REACHED:
                self._say(t, f"{fruit} reached by {arm}")
            else:
                self._say(t, f"{fruit} {kind.upper()}" + (f" ({arm} tried last)" if arm else "") + f": {e.reason}")
        elif kind == ev.COMMITTED:
            start, end = e.start_time.to_sec() - self.t0, e.end_time.to_sec() - self.t0
            c = {"goal_id": goal_id, "arm": arm, "committed": t, "planning_started": t - float(e.planning_time),
                 "planning_time": float(e.planning_time), "estimate": float(e.estimate), "attempt": int(e.attempt),
                 "reworks": int(e.reworks),
                 "reworked": [[float(a), float(b)] for a, b in zip(e.reworked_start, e.reworked_end)],
                 "start": start, "end": end, "start_key": _key(e.start_time)}
            self._commits.append(c)
            self._doing[arm] = goal_id
            self._say(t, commit_line(fruit, c))
        elif kind in (ev.REFUSED, ev.FAILED):
            self._refusals.append({"goal_id": goal_id, "arm": arm, "event": kind, "reason_code": e.reason_code,
                                   "reason": e.reason, "t": t})
            if self._doing.get(arm) == goal_id:
                del self._doing[arm]
            self._say(t, f"{fruit} {kind} ({arm}, {e.reason_code or 'no code'}): {e.reason}")
        elif kind == ev.MAKE_WAY:
            self._make_way.append({"arm": arm, "for_goal": goal_id, "t": t})
            self._say(t, f"{arm} makes way for {fruit} (goes home)")
        elif kind == ev.STOPPED:
            self._say(t, f"{arm} stopped ({fruit}): {e.reason}")

    def _late(self, e, t):
        """The arm's latest commit for this goal ends (re-timed) or also starts (postponed) as the event says."""
        mine = [c for c in self._commits if c["arm"] == e.arm and c["goal_id"] == int(e.goal_id)]
        if not mine or e.end_time.is_zero():
            return
        mine[-1]["end"] = e.end_time.to_sec() - self.t0
        if e.reason_code == "start_postponed":
            mine[-1].update(start=e.start_time.to_sec() - self.t0, start_key=_key(e.start_time))
        self._say(t, f"{e.arm} {self._fruit(int(e.goal_id))}: {e.reason}")

    def on_status(self, msg):
        """One DualCommanderStatus: its counters, the reworks counter, the queue length, each arm's state."""
        self._status = {"counters": {k: int(getattr(msg, k)) for k in ("received",) + ev.OUTCOMES},
                        "reworks": int(msg.reworks) - self._reworks_before, "queue": len(msg.queue),
                        "arms": {a.arm: a.status for a in msg.arms}}

    def on_safety(self, msg):
        """One SafetyStatus (stamped on the cell's clock); a new collision gets a line."""
        before = self._safety["collisions"] if self._safety else 0
        t = msg.header.stamp.to_sec() - self.t0
        self._safety = {"collisions": int(msg.collisions), "last_collision": msg.last_collision,
                        "min_arm_arm_distance_ever": float(msg.min_arm_arm_distance_ever),
                        "min_time_margin_ever": float(msg.min_time_margin_ever), "t": t}
        if msg.collisions > before:
            self._say(t, f"COLLISION seen by the safety monitor ({msg.collisions} so far): {msg.last_collision}")

    # --- what the run asks -----------------------------------------------------------------------------------
    def finished(self, goal_ids):
        """True once every one of these goals has an outcome."""
        return all(g in self._outcomes for g in goal_ids)

    def progress_line(self, t):
        """One line on where the run stands: goals done, the queue, each arm, reworks, the safety monitor."""
        s = self._status
        arms = []
        for arm, state in s["arms"].items():
            goal_id = self._doing.get(arm) if state in ("waiting", "moving") else None
            what = "" if goal_id is None else " home" if goal_id == 0 else f" {self._fruit(goal_id)}"
            arms.append(f"{arm} {state}{what}")
        safety = (f"{self._safety['collisions']} collisions, min arm-arm "
                  f"{self._safety['min_arm_arm_distance_ever']:.3f} m" if self._safety else "no safety status yet")
        return (f"[{t - self.t0:6.1f} s] {len(self._outcomes)}/{len(self.goals)} goals done, "
                f"{s['queue']} queued; {'; '.join(arms)}; {s['reworks']} reworks; {safety}")

    def take_lines(self):
        lines, self._lines = self._lines, []
        return lines

    def record(self, scenario, end, joint_history, failure=""):
        """Everything recorded, as plain data (the input of build_report and the pictures); `end` absolute;
        `joint_history` {arm: [(stamp, joints)]} as the arms' joint states arrived (absolute stamps)."""
        fruit = [{"name": f.name, "goal_id": goal_id, "xyz": f.xyz, "rpy": f.rpy, "assign_to": f.assign_to,
                  "priority": f.priority, "wave": f.wave, "expect": f.expect}
                 for goal_id, f in sorted(self.goals.items())]
        joint_states = {}
        for arm in self.arms:
            samples = sorted(joint_history.get(arm, ()), key=lambda s: s[0])
            joint_states[arm] = {"t": [float(t) - self.t0 for t, _ in samples],
                                 "q": [[float(v) for v in q] for _, q in samples]}
        return {
            "scenario": scenario.name, "description": scenario.description, "planner": scenario.planner,
            "arms": list(self.arms), "fruit": fruit,
            "canopy": [{"name": o.name, "type": o.type, "dimensions": o.dimensions, "pose": o.pose.tolist()}
                       for o in scenario.canopy],
            "outcomes": dict(self._outcomes),
            "commits": [dict({k: v for k, v in c.items() if k != "start_key"},
                             started=self._started.get((c["arm"], c["start_key"]))) for c in self._commits],
            "refusals": list(self._refusals), "make_way": list(self._make_way), "joint_states": joint_states,
            "safety": dict(self._safety) if self._safety else None,
            "counters": dict(self._status["counters"]), "reworks": self._status["reworks"],
            "duration": end - self.t0, "failure": failure,
        }


def _key(stamp):
    """A ROS time as an exact key."""
    return (int(stamp.secs), int(stamp.nsecs))


def commit_line(fruit, c):
    """The progress line of one commit."""
    reworked = sum(b - a for a, b in c["reworked"])
    return (f"{c['arm']} takes {fruit} (goal {c['goal_id']}, attempt {c['attempt']}): planned in "
            f"{c['planning_time'] * 1e3:.1f} ms (estimate {c['estimate'] * 1e3:.0f} ms), "
            f"{c['reworks']} rework(s)" + (f" ({reworked:.2f} s of motion reworked)" if c["reworks"] else "")
            + f", waits {waited(c):.2f} s, moves {c['end'] - c['start']:.2f} s")


def executed_commits(record, arm):
    """The arm's commits in order, each one's end cut where the arm's next motion started: a motion stopped early
    ends no later than that. A motion that never started (no `started` event) ends at its start. Each also gets
    `ready`: when the arm could have started it — the end of its planning, or of the motion before it, whichever is
    later (an arm plans its next goal while it moves)."""
    commits = sorted((c for c in record["commits"] if c["arm"] == arm), key=lambda c: c["start"])
    out, previous_end = [], -float("inf")
    for c, nxt in zip(commits, commits[1:] + [None]):
        cut = nxt["start"] if nxt is not None else float("inf")
        end = c["start"] if c["started"] is None else min(c["end"], cut)
        out.append(dict(c, end=end, ready=max(c["planning_started"] + c["planning_time"], previous_end)))
        previous_end = end
    return out


def waited(commit):
    """Seconds the arm waited, ready (planned, and done with its motion before), for its trajectory to start."""
    ready = commit.get("ready", commit["planning_started"] + commit["planning_time"])
    return max(commit["start"] - ready, 0.0)

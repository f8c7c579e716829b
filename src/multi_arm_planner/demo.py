"""The harvesting demo (`make demo`, scripts/demo): a scenario file, its run in the simulated default cell, what the
cell reported during the run, and the report.

Scenario parsing, the Recorder, the report and the progress lines are ROS-free (test/python/test_demo.py); only
`run_scenario` talks ROS, importing rospy when called. The scenario format is described in docs/demo.md."""

import argparse
import collections
import dataclasses
import glob
import json
import math
import os
import re
import shutil
import signal
import statistics
import sys
import tempfile
import threading
import time

import numpy as np
import yaml

OUTCOMES = ("reached", "rejected", "discarded", "cleared", "expired")
PLANNERS = ("rrt", "rrt_star", "birrt", "birrt_star")
SHAPES = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length"), "capsule": ("radius", "length")}
OUTPUT_FILES = ("report.md", "report.json", "timeline.png", "cell.gif", "commander.log", "safety_monitor.log")
ENTRY = re.compile(r"^(\d+): (\w+)(?: \((.*)\))?$")  # a goals_list entry: "id: outcome (reason)"
CURRENT_GOAL = re.compile(r"^goal (\d+)\b")          # GroupCommanderStatus.current_goal
# The commander's log lines (module_log): a refused attempt, and an idle arm sent home to make way.
REFUSED = re.compile(r"\[commander\] goal (\d+): (.*)$")
MAKING_WAY = re.compile(r"\[commander\] (\w+): making way")


class ScenarioError(ValueError):
    """The scenario file is malformed; the message says where and what."""


# ---- scenario ------------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class Obstacle:
    """An environment object of the scenario: type and dimensions as EnvironmentObject.msg has them, 4x4 pose."""
    name: str
    type: str
    dimensions: list
    pose: np.ndarray


@dataclasses.dataclass
class Fruit:
    """One goal of the scenario: the tool pose that picks the fruit (xyz, rpy in the world frame), who may take it,
    its priority, its wave (sent once every fruit of the earlier waves has an outcome), and what should become of
    it (expect: an outcome, or None for no expectation)."""
    name: str
    xyz: list
    rpy: list
    assign_to: str = ""
    priority: int = 0
    wave: int = 0
    expect: str = None

    @property
    def pose(self):
        return pose_matrix(self.xyz, self.rpy)


@dataclasses.dataclass
class Scenario:
    name: str
    description: str
    planner: str
    timeout: float   # s for the whole harvest
    canopy: list     # [Obstacle]
    fruit: list      # [Fruit], in file order


def rotation_rpy(rpy):
    """The URDF convention (as config/two_arms.yaml): roll about x, then pitch about y, then yaw about z, fixed axes."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def pose_matrix(xyz, rpy):
    m = np.eye(4)
    m[:3, :3] = rotation_rpy(rpy)
    m[:3, 3] = xyz
    return m


def _mapping(value, where, required, optional):
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {type(value).__name__} {value!r}")
    unknown = [k for k in value if k not in required and k not in optional]
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))} "
                            f"(allowed: {', '.join(list(required) + list(optional))})")
    missing = [k for k in required if k not in value]
    if missing:
        raise ScenarioError(f"{where}: missing key(s) {', '.join(map(repr, missing))}")
    return value


def _number(value, where, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{where}: expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise ScenarioError(f"{where}: must be positive, got {value!r}")
    return float(value)


def _vector(value, n, where):
    if not isinstance(value, list) or len(value) != n:
        raise ScenarioError(f"{where}: expected a list of {n} numbers, got {value!r}")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def _string(value, where):
    if not isinstance(value, str):
        raise ScenarioError(f"{where}: expected a string, got {value!r}")
    return value


def _integer(value, where, low, high=None):
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        bounds = f">= {low}" if high is None else f"{low}..{high}"
        raise ScenarioError(f"{where}: expected an integer {bounds}, got {value!r}")
    return value


def _name(value, where, seen):
    name = _string(value, where)
    if not re.fullmatch(r"[A-Za-z0-9_\-]+", name):
        raise ScenarioError(f"{where}: {name!r} must be letters, digits, '_' or '-'")
    if name in seen:
        raise ScenarioError(f"{where}: {name!r} is used twice")
    seen.add(name)
    return name


def _obstacle(entry, where, seen, cell_objects):
    _mapping(entry, where, ("name", "type", "xyz"), ("size", "radius", "length", "rpy"))
    name = _name(entry["name"], where + ".name", seen)
    if name in cell_objects:
        raise ScenarioError(f"{where}.name: the cell already has an object {name!r}")
    kind = _string(entry["type"], where + ".type")
    if kind not in SHAPES:
        raise ScenarioError(f"{where}.type: {kind!r} is not one of {', '.join(SHAPES)}")
    given = {k for k in ("size", "radius", "length") if k in entry}
    if given != set(SHAPES[kind]):
        raise ScenarioError(f"{where}: a {kind} takes exactly {' and '.join(SHAPES[kind])}, got "
                            f"{', '.join(sorted(given)) or 'none'}")
    if kind == "box":
        dimensions = _vector(entry["size"], 3, where + ".size")
        if min(dimensions) <= 0:
            raise ScenarioError(f"{where}.size: every side must be positive, got {entry['size']!r}")
    else:
        dimensions = [_number(entry[k], f"{where}.{k}", positive=True) for k in SHAPES[kind]]
    pose = pose_matrix(_vector(entry["xyz"], 3, where + ".xyz"),
                       _vector(entry.get("rpy", [0, 0, 0]), 3, where + ".rpy"))
    return Obstacle(name, kind, dimensions, pose)


def _fruit(entry, where, seen, arms):
    _mapping(entry, where, ("name", "xyz", "rpy"), ("assign_to", "priority", "wave", "expect"))
    assign_to = _string(entry.get("assign_to", ""), where + ".assign_to")
    if assign_to and assign_to not in arms:
        raise ScenarioError(f"{where}.assign_to: unknown arm {assign_to!r} (expected '' or one of {', '.join(arms)})")
    priority = _integer(entry.get("priority", 0), where + ".priority", 0, 255)  # GoalPose's uint8
    wave = _integer(entry.get("wave", 0), where + ".wave", 0)
    expect = entry.get("expect")
    if expect is not None and expect not in OUTCOMES:
        raise ScenarioError(f"{where}.expect: {expect!r} is not one of {', '.join(OUTCOMES)}")
    return Fruit(_name(entry["name"], where + ".name", seen), _vector(entry["xyz"], 3, where + ".xyz"),
                 _vector(entry["rpy"], 3, where + ".rpy"), assign_to, priority, wave, expect)


def parse_scenario(text, arms, cell_objects=()):
    """A Scenario from YAML text, for a cell with these arm names whose environment already holds objects of the
    names `cell_objects`; ScenarioError says what is wrong and where (a key path such as fruit[3].assign_to)."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ScenarioError(f"not valid YAML: {e}") from None
    _mapping(data, "the scenario", ("name", "fruit"), ("description", "planner", "timeout", "canopy"))
    name = _string(data["name"], "name")
    description = _string(data.get("description", ""), "description")
    planner = _string(data.get("planner", "birrt"), "planner")
    if planner not in PLANNERS:
        raise ScenarioError(f"planner: {planner!r} is not one of {', '.join(PLANNERS)}")
    canopy, fruit = data.get("canopy", []), data["fruit"]
    if not isinstance(canopy, list):
        raise ScenarioError(f"canopy: expected a list of objects, got {canopy!r}")
    if not isinstance(fruit, list) or not fruit:
        raise ScenarioError(f"fruit: expected a non-empty list of fruit, got {fruit!r}")
    seen = set()
    canopy = [_obstacle(o, f"canopy[{i}]", seen, set(cell_objects)) for i, o in enumerate(canopy)]
    seen = set()
    fruit = [_fruit(f, f"fruit[{i}]", seen, arms) for i, f in enumerate(fruit)]
    timeout = _number(data.get("timeout", 60.0 + 10.0 * len(fruit)), "timeout", positive=True)
    return Scenario(name, description, planner, timeout, canopy, fruit)


def load_scenario(path, cell):
    """The Scenario in file `path` for `cell`; ScenarioError names the file."""
    if not os.path.isfile(path):
        raise ScenarioError(f"scenario file {path!r} does not exist")
    with open(path) as f:
        text = f.read()
    try:
        return parse_scenario(text, cell.arms, [o["name"] for o in cell.objects()])
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}") from None


# ---- recording -----------------------------------------------------------------------------------------------------
class Recorder:
    """What the cell reports during a run, as plain data (`record()`), and the live progress lines (`take_lines()`).

    Thread safe: the rospy callbacks feed it from their threads. Every time is in seconds after `t0` (the moment
    the first goal was sent; on the cell's clock). `goals` maps each goal id to its Fruit."""

    def __init__(self, arm_joints, goals, t0, reworks_before=0):
        self.t0 = float(t0)
        self.arm_joints = {arm: list(names) for arm, names in arm_joints.items()}
        self.goals = dict(goals)
        self._reworks_before = int(reworks_before)
        self._lock = threading.Lock()
        self._lines = []
        self._outcomes = {}
        self._commits = []
        self._joints = {arm: ([], []) for arm in self.arm_joints}
        self._safety = None
        self._status = {"counters": {}, "reworks": 0, "queue": 0, "arms": {}}
        self._refusals = []
        self._make_way = []

    def _say(self, t, text):
        self._lines.append(f"[{t:6.1f} s] {text}")

    def _fruit(self, goal_id):
        return self.goals[goal_id].name if goal_id in self.goals else f"goal {goal_id}"

    def on_status(self, t, arms, counters, reworks, queue):
        """One DualCommanderStatus: `arms` {arm: (status, current_goal, goals_list)}, the outcome counters, the
        reworks counter, the queue length."""
        with self._lock:
            t -= self.t0
            self._status = {"counters": dict(counters), "reworks": int(reworks) - self._reworks_before,
                            "queue": int(queue), "arms": {a: (s, g) for a, (s, g, _) in arms.items()}}
            for arm, (_, _, entries) in arms.items():
                for entry in entries:
                    m = ENTRY.match(entry)
                    if not m or int(m.group(1)) not in self.goals or int(m.group(1)) in self._outcomes:
                        continue
                    goal_id, outcome, reason = int(m.group(1)), m.group(2), m.group(3) or ""
                    self._outcomes[goal_id] = {"arm": arm, "outcome": outcome, "reason": reason, "t": t}
                    if outcome == "reached":
                        self._say(t, f"{self._fruit(goal_id)} reached by {arm}")
                    else:
                        self._say(t, f"{self._fruit(goal_id)} {outcome.upper()} ({arm} tried last): {reason}")

    def on_committed(self, goal_id, arm, committed, planning_started, planning_time, estimate, attempt, reworks,
                     reworked, start, duration):
        """One CommittedPlan; times absolute except `reworked` ([(start, end)] after the trajectory's start) and
        `duration`. Make-way moves (goal_id 0) come from the commander's log instead, with their reason."""
        if not goal_id:
            return
        with self._lock:
            c = {"goal_id": int(goal_id), "arm": arm, "committed": committed - self.t0,
                 "planning_started": planning_started - self.t0, "planning_time": float(planning_time),
                 "estimate": float(estimate), "attempt": int(attempt), "reworks": int(reworks),
                 "reworked": [[float(a), float(b)] for a, b in reworked], "start": start - self.t0,
                 "end": start - self.t0 + duration}
            self._commits.append(c)
            if goal_id not in self.goals:
                return
            self._say(c["committed"], commit_line(self._fruit(goal_id), c))

    def on_joint_state(self, t, names, positions):
        """One JointState: recorded for every arm whose joints it carries."""
        index = {n: i for i, n in enumerate(names)}
        with self._lock:
            for arm, joints in self.arm_joints.items():
                if all(n in index for n in joints):
                    times, qs = self._joints[arm]
                    times.append(t - self.t0)
                    qs.append([positions[index[n]] for n in joints])

    def on_safety(self, t, collisions, last_collision, min_arm_arm_distance_ever):
        with self._lock:
            before = self._safety["collisions"] if self._safety else 0
            self._safety = {"collisions": int(collisions), "last_collision": last_collision,
                            "min_arm_arm_distance_ever": float(min_arm_arm_distance_ever), "t": t - self.t0}
            if collisions > before:
                self._say(t - self.t0, f"COLLISION seen by the safety monitor ({collisions} so far): {last_collision}")

    def on_log_line(self, t, line):
        """One line of the commander's log file: refused attempts and make-way moves are recorded."""
        with self._lock:
            t -= self.t0
            m = REFUSED.search(line)
            if m and int(m.group(1)) in self.goals:
                goal_id = int(m.group(1))
                self._refusals.append({"goal_id": goal_id, "reason": m.group(2), "t": t})
                self._say(t, f"{self._fruit(goal_id)} refused: {m.group(2)}")
                return
            m = MAKING_WAY.search(line)
            if m:
                self._make_way.append({"arm": m.group(1), "t": t})
                self._say(t, f"{m.group(1)} makes way for the other arm (goes home)")

    def safety_since(self, t):
        """True once a safety message stamped after absolute time t has arrived."""
        with self._lock:
            return self._safety is not None and self._safety["t"] + self.t0 > t

    def finished(self, goal_ids):
        """True once every one of these goals has an outcome."""
        with self._lock:
            return all(g in self._outcomes for g in goal_ids)

    def progress_line(self, t):
        """One line on where the run stands: goals done, the queue, each arm, reworks, the safety monitor."""
        with self._lock:
            s = self._status
            arms = []
            for arm, (status, current) in s["arms"].items():
                goal_id = current_goal_id(current)
                doing = "planning" if status == "idle" and current else status
                arms.append(f"{arm} {doing}" + (f" {self._fruit(goal_id)}" if goal_id and doing != "idle" else ""))
            safety = (f"{self._safety['collisions']} collisions, min arm-arm "
                      f"{self._safety['min_arm_arm_distance_ever']:.3f} m" if self._safety else "no safety status yet")
            return (f"[{t - self.t0:6.1f} s] {len(self._outcomes)}/{len(self.goals)} goals done, "
                    f"{s['queue']} queued; {'; '.join(arms)}; {s['reworks']} reworks; {safety}")

    def take_lines(self):
        with self._lock:
            lines, self._lines = self._lines, []
            return lines

    def record(self, scenario, end, failure=""):
        """Everything recorded, as plain data (the input of build_report and the pictures); `end` absolute."""
        with self._lock:
            fruit = [{"name": f.name, "goal_id": goal_id, "xyz": f.xyz, "rpy": f.rpy, "assign_to": f.assign_to,
                      "priority": f.priority, "wave": f.wave, "expect": f.expect}
                     for goal_id, f in sorted(self.goals.items())]
            return {
                "scenario": scenario.name, "description": scenario.description, "planner": scenario.planner,
                "arms": list(self.arm_joints), "fruit": fruit,
                "canopy": [{"name": o.name, "type": o.type, "dimensions": o.dimensions, "pose": o.pose.tolist()}
                           for o in scenario.canopy],
                "outcomes": dict(self._outcomes), "commits": list(self._commits),
                "refusals": list(self._refusals), "make_way": list(self._make_way),
                "joint_states": {arm: {"t": list(t), "q": [list(q) for q in qs]}
                                 for arm, (t, qs) in self._joints.items()},
                "safety": dict(self._safety) if self._safety else None,
                "counters": dict(self._status["counters"]), "reworks": self._status["reworks"],
                "duration": end - self.t0, "failure": failure,
            }


def current_goal_id(current_goal):
    """The goal id in a GroupCommanderStatus.current_goal ("goal 7 (priority ...) at [...]"), or None."""
    m = CURRENT_GOAL.match(current_goal)
    return int(m.group(1)) if m else None


def commit_line(fruit, c):
    """The progress line of one commit."""
    reworked = sum(b - a for a, b in c["reworked"])
    return (f"{c['arm']} takes {fruit} (goal {c['goal_id']}, attempt {c['attempt']}): planned in "
            f"{c['planning_time'] * 1e3:.1f} ms (estimate {c['estimate'] * 1e3:.0f} ms), "
            f"{c['reworks']} rework(s)" + (f" ({reworked:.2f} s of motion reworked)" if c["reworks"] else "")
            + f", waits {waited(c):.2f} s, moves {c['end'] - c['start']:.2f} s")


def executed_commits(record, arm):
    """The arm's commits in order, each one's end cut where the arm's next planning attempt began: a motion
    stopped early ends no later than that (an arm's worker plans again only once its arm is done)."""
    commits = sorted((c for c in record["commits"] if c["arm"] == arm), key=lambda c: c["planning_started"])
    return [dict(c, end=min(c["end"], nxt["planning_started"])) for c, nxt in zip(commits, commits[1:])] + commits[-1:]


def waited(commit):
    """Seconds the arm waited between the end of planning and the start of its trajectory."""
    return max(commit["start"] - commit["planning_started"] - commit["planning_time"], 0.0)


# ---- report --------------------------------------------------------------------------------------------------------
def arm_distances(cell, joint_states):
    """(times, minimum arm-arm distance) at every recorded joint state: each arm where its last message put it.
    Starts once every arm has been seen."""
    arms = [a for a in cell.arms if a in joint_states]
    series = {a: (np.asarray(joint_states[a]["t"], dtype=float), np.asarray(joint_states[a]["q"], dtype=float))
              for a in arms}
    if not arms or any(len(t) == 0 for t, _ in series.values()):
        return np.zeros(0), np.zeros(0)
    times = np.unique(np.concatenate([t for t, _ in series.values()]))
    times = times[times >= max(t[0] for t, _ in series.values())]
    q = np.tile(cell.home, (len(times), 1))
    for arm, (t, qs) in series.items():
        q[:, cell.arm_slice(arm)] = qs[np.searchsorted(t, times, side="right") - 1]
    return times, np.array([cell.clearance(row)["arm_arm"] for row in q])


def generic(reason):
    """A reason with its numbers replaced by #, so that equal reasons group."""
    return re.sub(r"(?<![\w.])-?\d+(\.\d+)?(?![\w])", "#", reason)


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


def build_report(record, distances):
    """The report (a JSON-able dict) of a record and the arm-arm distances at its joint states: per goal, per arm,
    totals, and whether the run succeeded (problems says why not)."""
    executed = {arm: executed_commits(record, arm) for arm in record["arms"]}
    by_goal, refused = {}, {}
    for c in sorted((c for commits in executed.values() for c in commits), key=lambda c: c["planning_started"]):
        by_goal.setdefault(c["goal_id"], []).append(c)
    for r in record["refusals"]:
        refused.setdefault(r["goal_id"], []).append(r["reason"])
    goals = []
    for f in record["fruit"]:
        o = record["outcomes"].get(f["goal_id"], {"arm": "", "outcome": "unfinished", "reason": "", "t": None})
        commits = by_goal.get(f["goal_id"], [])
        last = commits[-1] if commits else None
        goals.append({
            "fruit": f["name"], "goal_id": f["goal_id"], "assign_to": f["assign_to"], "priority": f["priority"],
            "arm": (last["arm"] if last else o["arm"]) if o["outcome"] != "rejected" else "",
            "outcome": o["outcome"], "reason": o["reason"], "finished_at": o["t"], "expected": f["expect"],
            "as_expected": f["expect"] is None or f["expect"] == o["outcome"],
            "commits": len(commits), "attempt": last["attempt"] if last else None,
            "refused": len(refused.get(f["goal_id"], [])), "refusal_reasons": refused.get(f["goal_id"], []),
            "planning_ms": last["planning_time"] * 1e3 if last else None,
            "estimate_ms": last["estimate"] * 1e3 if last else None,
            "reworks": sum(c["reworks"] for c in commits),
            "reworked_s": sum(b - a for a, b in last["reworked"]) if last else None,
            "waited_s": waited(last) if last else None,
            "executed_s": last["end"] - last["start"] if last and o["outcome"] == "reached" else None,
        })
    counts = {k: sum(g["outcome"] == k for g in goals) for k in OUTCOMES + ("unfinished",)}
    per_arm = {}
    for arm in record["arms"]:
        mine = executed[arm]
        per_arm[arm] = {"reached": sum(g["outcome"] == "reached" and g["arm"] == arm for g in goals),
                        "commits": len(mine), "planning_s": sum(c["planning_time"] for c in mine),
                        "waiting_s": sum(waited(c) for c in mine), "moving_s": sum(c["end"] - c["start"] for c in mine)}
    planning = [g["planning_ms"] for g in goals if g["planning_ms"] is not None]
    safety = record["safety"] or {}
    touching = int(np.sum(np.asarray(distances) <= 0.0))
    totals = {
        "goals": len(goals), "outcomes": counts, "duration_s": record["duration"],
        "reworks": record["reworks"], "reworked_goals": sum(g["reworks"] > 0 for g in goals),
        "planning_ms_median": statistics.median(planning) if planning else None,
        "planning_ms_max": max(planning) if planning else None,
        "waited_s": sum(g["waited_s"] or 0.0 for g in goals),
        "refused_attempts": len(record["refusals"]),
        "refusals_by_reason": dict(collections.Counter(generic(r["reason"]) for r in record["refusals"]).most_common()),
        "make_way_moves": len(record["make_way"]),
        "min_arm_arm_distance": _finite(float(np.min(distances))) if len(distances) else None,
        "min_arm_arm_distance_monitor": _finite(safety.get("min_arm_arm_distance_ever")),
        "collisions": safety.get("collisions"), "last_collision": safety.get("last_collision", ""),
        "recorded_states": int(len(distances)), "recorded_states_in_contact": touching,
    }
    problems = []
    if record["failure"]:
        problems.append(record["failure"])
    if record["safety"] is None:
        problems.append("no status from the safety monitor")
    elif safety["collisions"]:
        problems.append(f"the safety monitor saw {safety['collisions']} collision(s), last {safety['last_collision']}")
    if touching:
        problems.append(f"{touching} recorded joint states have the arms in contact")
    for g in goals:
        if not g["as_expected"]:
            problems.append(f"{g['fruit']}: expected {g['expected']}, got {g['outcome']}"
                            + (f" ({g['reason']})" if g["reason"] else ""))
    return {"scenario": record["scenario"], "description": record["description"], "planner": record["planner"],
            "success": not problems, "problems": problems, "totals": totals, "per_arm": per_arm, "goals": goals}


def _fmt(value, spec, missing="–"):
    return missing if value is None else format(value, spec)


def _goal_rows(report):
    return [(g["fruit"], str(g["goal_id"]), g["arm"] or "–", g["outcome"] + ("" if g["as_expected"] else " (!)"),
             str(g["refused"]), _fmt(g["planning_ms"], ".1f"), str(g["reworks"]), _fmt(g["reworked_s"], ".2f"),
             _fmt(g["waited_s"], ".2f"), _fmt(g["executed_s"], ".2f")) for g in report["goals"]]


GOAL_COLUMNS = ("fruit", "goal", "arm", "outcome", "refused", "plan ms", "reworks", "reworked s", "waited s", "moved s")


def _totals_lines(report):
    t = report["totals"]
    counts = ", ".join(f"{k} {v}" for k, v in t["outcomes"].items() if v)
    arms = "; ".join(f"{arm}: {a['reached']} reached, {a['moving_s']:.1f} s moving, {a['waiting_s']:.1f} s waiting, "
                     f"{a['planning_s'] * 1e3:.0f} ms planning" for arm, a in report["per_arm"].items())
    return [f"{t['goals']} goals in {t['duration_s']:.1f} s: {counts}.",
            f"Per arm: {arms}.",
            f"Reworks: {t['reworks']} stretches (commander counter), in the committed plans of "
            f"{t['reworked_goals']} goals. "
            f"Planning of the committed attempts: median {_fmt(t['planning_ms_median'], '.1f')} ms, "
            f"max {_fmt(t['planning_ms_max'], '.1f')} ms. Refused attempts (retried): {t['refused_attempts']}; "
            f"make-way moves home: {t['make_way_moves']}.",
            f"Minimum arm-arm distance: {_fmt(t['min_arm_arm_distance'], '.3f')} m over {t['recorded_states']} "
            f"recorded joint states, {_fmt(t['min_arm_arm_distance_monitor'], '.3f')} m by the safety monitor. "
            f"Collisions (safety monitor): {_fmt(t['collisions'], 'd', 'unknown')}."]


def summary_table(report, output_dir):
    """The plain-text summary printed at the end of a run."""
    rows = [GOAL_COLUMNS] + _goal_rows(report)
    widths = [max(len(r[i]) for r in rows) for i in range(len(GOAL_COLUMNS))]
    lines = ["  ".join(c.ljust(w) if i < 4 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
             for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines += [""] + _totals_lines(report)
    lines.append("Result: " + ("success" if report["success"] else "FAILED: " + "; ".join(report["problems"])))
    lines.append(f"Report and pictures: {output_dir}")
    return "\n".join(lines)


def report_markdown(report):
    t = report["totals"]
    lines = [f"# Harvest demo: {report['scenario']}", ""]
    if report["description"]:
        lines += [report["description"].strip(), ""]
    lines += [f"Planner {report['planner']}. Result: **" + ("success" if report["success"] else "failed") + "**"
              + ("" if report["success"] else ": " + "; ".join(report["problems"])), ""]
    lines += [f"- {line}" for line in _totals_lines(report)] + [""]
    lines += ["| " + " | ".join(GOAL_COLUMNS) + " |", "|" + "|".join("---" if i < 4 else "---:" for i in
                                                                     range(len(GOAL_COLUMNS))) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in _goal_rows(report)]
    reasons = [f"- {g['fruit']} ({g['outcome']}): {g['reason']}" for g in report["goals"]
               if g["outcome"] != "reached" and g["reason"]]
    if reasons:
        lines += ["", "Goals not reached:", ""] + reasons
    if t["refusals_by_reason"]:
        lines += ["", "Refused attempts, by reason (each time the goal went back to the queue):", ""]
        lines += [f"- {count} × {reason}" for reason, count in t["refusals_by_reason"].items()]
    lines += ["", "Columns: *refused* counts the goal's attempts that were refused and retried (from the commander's "
              "log), *plan ms* the time Plan took in the last committed attempt, *reworks* the stretches Rework "
              "replaced in the goal's committed plans, *reworked s* their duration in the last one, *waited s* the "
              "time between the end of planning and the start of the motion, *moved s* the executed trajectory's "
              "duration. (!) marks an outcome the scenario did not expect.", "",
              f"{t['recorded_states']} joint states recorded; {t['recorded_states_in_contact']} with the arms in "
              "contact.", "",
              "![timeline: planning, waiting and moving of each arm, and the arm-arm distance](timeline.png)", "",
              "![the two arms harvesting](cell.gif)", ""]
    return "\n".join(lines)


def json_ready(value):
    """`value` with numpy scalars as floats and non-finite floats as None (JSON has no infinity)."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (bool, str, int)) or value is None:
        return value
    value = float(value)
    return value if math.isfinite(value) else None


class LogFollower:
    """The lines appended to a log file since the last call; the file (the newest matching `pattern`) may appear
    only after the follower was made."""

    def __init__(self, pattern):
        self.pattern = pattern
        self._file = None
        self._partial = ""

    def new_lines(self):
        if self._file is None:
            paths = sorted(glob.glob(self.pattern))
            if not paths:
                return []
            self._file = open(paths[-1])
        lines = (self._partial + self._file.read()).split("\n")
        self._partial = lines.pop()  # a line still being written
        return lines

    def close(self):
        if self._file is not None:
            self._file.close()


# ---- the run (ROS) -------------------------------------------------------------------------------------------------
class CellError(RuntimeError):
    """The cell did not come up or stopped answering."""


class CellRun:
    """One run of a scenario in the cell that a PrivateRos has launched: the rospy side of the demo (subscribers
    feeding a Recorder, the canopy through edit_environment, the goals)."""

    STARTUP_TIMEOUT = 90.0  # s for the cell to come up and take the canopy
    STATUS_SILENCE = 5.0    # s without a commander status that count as the cell having stopped

    def __init__(self, scenario, cell, commander_log, out):
        import rospy
        from sensor_msgs.msg import JointState

        from .msg import CommittedPlan, DualCommanderStatus, Environment, GoalPose, SafetyStatus

        self.rospy = rospy
        self.scenario, self.cell, self.commander_log, self.out = scenario, cell, commander_log, out
        self.recorder = None  # made when the goals are sent; the callbacks record nothing before
        self._lock = threading.Lock()
        self._status, self._status_wall, self._environment = None, 0.0, None
        rospy.init_node("harvest_demo", anonymous=True, disable_signals=True)
        rospy.Subscriber("/two_arms/dual_commander/status", DualCommanderStatus, self._on_status, queue_size=20)
        rospy.Subscriber("/two_arms/dual_commander/committed", CommittedPlan, self._on_committed, queue_size=100)
        rospy.Subscriber("/two_arms/joint_states", JointState, self._on_joint_state, queue_size=500)
        rospy.Subscriber("/two_arms/safety", SafetyStatus, self._on_safety, queue_size=20)
        rospy.Subscriber("/two_arms/environment", Environment, self._on_environment, queue_size=2)
        self._goals = rospy.Publisher("/two_arms/dual_commander/goal_pose", GoalPose,
                                      queue_size=len(scenario.fruit) + 10)
        self._deadline = time.time() + self.STARTUP_TIMEOUT

    # --- callbacks (rospy's threads) ---
    def _on_status(self, msg):
        with self._lock:
            self._status, self._status_wall = msg, time.time()
        if self.recorder:
            self.recorder.on_status(msg.header.stamp.to_sec(),
                                    {s.arm: (s.status, s.current_goal, list(s.goals_list)) for s in msg.arms},
                                    {k: getattr(msg, k) for k in OUTCOMES + ("received",)}, msg.reworks,
                                    len(msg.queue))

    def _on_committed(self, msg):
        if self.recorder:
            points = msg.trajectory.points
            self.recorder.on_committed(
                msg.goal_id, msg.arm, msg.header.stamp.to_sec(), msg.planning_started.to_sec(), msg.planning_time,
                msg.estimate, msg.attempt, msg.reworks, list(zip(msg.reworked_start, msg.reworked_end)),
                msg.trajectory.header.stamp.to_sec(), points[-1].time_from_start.to_sec() if points else 0.0)

    def _on_joint_state(self, msg):
        if self.recorder:
            self.recorder.on_joint_state(msg.header.stamp.to_sec(), msg.name, msg.position)

    def _on_safety(self, msg):
        if self.recorder:
            self.recorder.on_safety(msg.header.stamp.to_sec(), msg.collisions, msg.last_collision,
                                    msg.min_arm_arm_distance_ever)

    def _on_environment(self, msg):
        with self._lock:
            self._environment = msg

    def _latest(self, key):
        with self._lock:
            return getattr(self, key)

    def _wait(self, ready, what):
        while not ready():
            if time.time() > self._deadline:
                raise CellError(f"{what} within {self.STARTUP_TIMEOUT:g} s of the start")
            time.sleep(0.05)

    # --- the run ---
    def wait_until_ready(self):
        """Until every arm is idle and the commander listens for goals."""
        def ready():
            s = self._latest("_status")
            return s is not None and s.arms and all(a.status == "idle" for a in s.arms) and \
                self._goals.get_num_connections() > 0
        self._wait(ready, "the cell did not come up")

    def add_canopy(self):
        """Adds the scenario's objects through edit_environment; returns once the environment topic (which the
        commander and the safety monitor mirror) holds them all."""
        from .msg import EnvironmentObject
        from .srv import EditEnvironment, EditEnvironmentRequest

        rospy = self.rospy
        try:
            rospy.wait_for_service("/two_arms/edit_environment", timeout=max(self._deadline - time.time(), 1.0))
            edit = rospy.ServiceProxy("/two_arms/edit_environment", EditEnvironment)
            for o in self.scenario.canopy:
                reply = edit(EditEnvironmentRequest(operation=EditEnvironmentRequest.ADD, object=EnvironmentObject(
                    name=o.name, type=o.type, dimensions=o.dimensions, pose=pose_msg(o.pose))))
                if not reply.success:
                    raise CellError(f"edit_environment refused canopy object {o.name!r}: {reply.error}")
        except rospy.ROSException as e:
            raise CellError(f"edit_environment: {e}") from None
        names = {o.name for o in self.scenario.canopy}

        def mirrored():
            env = self._latest("_environment")
            return env is not None and names <= {o.name for o in env.objects}
        self._wait(mirrored, "the environment topic did not show the canopy")
        # The mirrors apply the version in their own nodes' callbacks, a moment after it is published.
        time.sleep(0.5)
        self.out(f"demo: canopy of {len(names)} objects added (environment version "
                 f"{self._latest('_environment').version})")

    def harvest(self):
        """Sends every fruit and records until each has an outcome, the timeout passes or the commander falls
        silent; returns the record."""
        from geometry_msgs.msg import PoseStamped

        from .msg import GoalPose

        rospy, scenario = self.rospy, self.scenario
        status = self._latest("_status")
        base = status.received  # the commander numbers goals in the order it receives them
        in_order = sorted(scenario.fruit, key=lambda f: f.wave)  # stable: file order within a wave
        goals = {base + 1 + i: f for i, f in enumerate(in_order)}
        waves = [[g for g, f in goals.items() if f.wave == w] for w in sorted({f.wave for f in in_order})]
        self.commander_log.new_lines()  # what was logged before the goals is not the run's
        t0 = rospy.get_time()
        recorder = Recorder({arm: self.cell.arm_joint_names(arm) for arm in self.cell.arms}, goals, t0,
                            reworks_before=status.reworks)
        self.recorder = recorder
        frame = self.cell.config.get("frame", "world")

        def send(wave):
            for goal_id in wave:
                f = goals[goal_id]
                msg = GoalPose(pose=PoseStamped(pose=pose_msg(f.pose)), assign_to=f.assign_to, priority=f.priority)
                msg.pose.header.frame_id = frame
                msg.pose.header.stamp = rospy.Time.now()
                self._goals.publish(msg)
            self.out(f"[{rospy.get_time() - t0:6.1f} s] wave {goals[wave[0]].wave}: {len(wave)} fruit sent "
                     f"(goals {wave[0]}..{wave[-1]})")

        sent, failure, last_progress = [], "", time.time()
        while True:
            self._report_progress()
            if recorder.finished(sent):
                if not waves:
                    break
                send(waves[0])
                sent += waves.pop(0)
            if time.time() - self._latest("_status_wall") > self.STATUS_SILENCE:
                failure = "the commander stopped publishing its status"
                break
            if rospy.get_time() - t0 > scenario.timeout:
                failure = f"not every goal had an outcome after the timeout of {scenario.timeout:g} s"
                break
            if time.time() - last_progress >= 5.0:
                self.out(recorder.progress_line(rospy.get_time()))
                last_progress = time.time()
            time.sleep(0.05)
        end = rospy.get_time()
        # The safety monitor's verdict on the whole run: a message published after the last outcome.
        while not recorder.safety_since(end) and rospy.get_time() < end + 5.0:
            time.sleep(0.05)
        self._report_progress()
        return recorder.record(scenario, end, failure)

    def _report_progress(self):
        for line in self.commander_log.new_lines():
            self.recorder.on_log_line(self.rospy.get_time(), line)
        for line in self.recorder.take_lines():
            self.out(line)


def pose_msg(m):
    """geometry_msgs/Pose of a 4x4."""
    from geometry_msgs.msg import Pose

    from .goal_input import quaternion_from_matrix

    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in m[:3, 3])
    o = pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_matrix(m[:3, :3])
    return pose


def run_scenario(scenario, cell, output_dir, out=print):
    """Starts the default cell (its own master, its own ROS_HOME), adds the canopy, harvests, stops the cell (also
    on errors and Ctrl-C); returns the record. The logs of the commander and of the safety monitor (its collision
    events in detail) are kept in output_dir."""
    from .ros_launch import PrivateRos

    ros_home = tempfile.mkdtemp(prefix="demo_ros_")
    os.environ["ROS_HOME"] = ros_home  # the nodes' logs, the commander's module log among them
    commander_log = LogFollower(os.path.join(ros_home, "multi_arm_planner", "*.log"))
    try:
        with PrivateRos(log_dir=os.path.join(ros_home, "log")) as ros:
            out(f"demo: starting the cell (private ROS master on port {ros.port}) ...")
            ros.launch("two_arms.launch", f"planner:={scenario.planner}")
            run = CellRun(scenario, cell, commander_log, out)
            run.wait_until_ready()
            if scenario.canopy:
                run.add_canopy()
            record = run.harvest()
            run.rospy.signal_shutdown("harvest demo done")
        out("demo: cell stopped")
        return record
    finally:
        commander_log.close()
        for pattern, name in (("multi_arm_planner/*.log", "commander.log"), ("log/*/*safety_monitor*.log",
                                                                             "safety_monitor.log")):
            for path in glob.glob(os.path.join(ros_home, pattern)):
                shutil.copyfile(path, os.path.join(output_dir, name))
        shutil.rmtree(ros_home, ignore_errors=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description="The harvesting demo: the simulated two-arm cell picks the fruit of a "
                                                 "scenario (format: docs/demo.md) and reports on it.")
    parser.add_argument("--scenario", required=True, help="scenario YAML file")
    parser.add_argument("--output", required=True, help="directory for report.md, report.json and the pictures")
    args = parser.parse_args(argv)
    # A TERM (e.g. from a test's timeout) unwinds like Ctrl-C, through PrivateRos' exit: the cell is stopped.
    signal.signal(signal.SIGTERM, signal.default_int_handler)

    from . import Cell
    from .demo_render import render_animation, render_timeline

    cell = Cell.load()
    try:
        scenario = load_scenario(args.scenario, cell)
    except ScenarioError as e:
        print(f"demo: {e}", file=sys.stderr)
        return 2
    output = os.path.abspath(args.output)
    os.makedirs(output, exist_ok=True)
    for name in OUTPUT_FILES:  # no picture of an earlier run may pass for this one's
        if os.path.exists(os.path.join(output, name)):
            os.remove(os.path.join(output, name))
    print(f"demo: scenario {scenario.name!r}: {len(scenario.fruit)} fruit, {len(scenario.canopy)} canopy objects, "
          f"planner {scenario.planner}", flush=True)
    started = time.time()
    try:
        record = run_scenario(scenario, cell, output, out=lambda line: print(line, flush=True))
    except CellError as e:
        print(f"demo: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("demo: interrupted; the cell is stopped", file=sys.stderr)
        return 130

    times, distances = arm_distances(cell, record["joint_states"])
    report = build_report(record, distances)
    with open(os.path.join(output, "report.json"), "w") as f:
        json.dump(json_ready(report), f, indent=2)
    with open(os.path.join(output, "report.md"), "w") as f:
        f.write(report_markdown(report))
    print("demo: rendering timeline.png and cell.gif ...", flush=True)
    render_timeline(record, times, distances, os.path.join(output, "timeline.png"))
    render_animation(cell, record, os.path.join(output, "cell.gif"))
    print(f"demo: done in {time.time() - started:.0f} s\n", flush=True)
    print(summary_table(report, output))
    return 0 if report["success"] else 1

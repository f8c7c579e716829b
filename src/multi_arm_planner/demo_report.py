"""The harvest demo's report, from a run's record (demo_recorder.Recorder.record): the arm-arm distance along the
recorded joint states, the per-goal, per-arm and total figures, the verdict (every goal's outcome against its
`expect`, collisions, contacts, a failed run), and its text forms (report.md, the summary table). ROS-free."""

import collections
import math
import statistics

import numpy as np

from .demo_recorder import executed_commits, waited
from .goal_events import OUTCOMES


def arm_states(joint_states, arms, times):
    """{arm: (len(times), joints) array}: every arm at the same instants `times`, each joint interpolated (np.interp)
    between the arm's own stamped samples (held at its first / last sample outside them). Pairing each arm's latest
    message by arrival instead would put the arms at different instants."""
    out = {}
    for arm in arms:
        t = np.asarray(joint_states[arm]["t"], dtype=float)
        q = np.asarray(joint_states[arm]["q"], dtype=float).reshape(len(t), -1)
        if not len(t):
            raise ValueError(f"no joint states of {arm}")
        order = np.argsort(t, kind="stable")
        t, q = t[order], q[order]
        out[arm] = np.column_stack([np.interp(times, t, q[:, j]) for j in range(q.shape[1])])
    return out


def arm_distances(cell, joint_states):
    """(times, minimum arm-arm distance): the cell's clearance at every recorded stamp of any arm within the span
    that every arm's samples cover, each arm interpolated to that instant (arm_states)."""
    arms = [a for a in cell.arms if a in joint_states]
    stamps = [np.asarray(joint_states[a]["t"], dtype=float) for a in arms]
    if not arms or any(len(t) == 0 for t in stamps):
        return np.zeros(0), np.zeros(0)
    times = np.unique(np.concatenate(stamps))
    times = times[(times >= max(t.min() for t in stamps)) & (times <= min(t.max() for t in stamps))]
    states = arm_states(joint_states, arms, times)
    q = np.tile(cell.home, (len(times), 1))
    for arm in arms:
        q[:, cell.arm_slice(arm)] = states[arm]
    return times, np.array([cell.clearance(row)["arm_arm"] for row in q])


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


def build_report(record, distances):
    """The report (a JSON-able dict) of a record and the arm-arm distances at its joint states: per goal, per arm,
    totals, and whether the run succeeded (problems says why not): every goal must end as its fruit's `expect`
    says (`reached` unless the scenario says otherwise), with no collision and no recorded contact."""
    executed = {arm: executed_commits(record, arm) for arm in record["arms"]}
    by_goal, refused = {}, {}
    for c in sorted((c for commits in executed.values() for c in commits), key=lambda c: c["planning_started"]):
        by_goal.setdefault(c["goal_id"], []).append(c)
    for r in record["refusals"]:
        refused.setdefault(r["goal_id"], []).append(f"{r['reason_code'] or r['event']}: {r['reason']}")
    goals = []
    for f in record["fruit"]:
        o = record["outcomes"].get(f["goal_id"], {"arm": "", "outcome": "unfinished", "reason": "", "t": None})
        commits = by_goal.get(f["goal_id"], [])
        last = commits[-1] if commits else None
        goals.append({
            "fruit": f["name"], "goal_id": f["goal_id"], "assign_to": f["assign_to"], "priority": f["priority"],
            "arm": (last["arm"] if last else o["arm"]) if o["outcome"] != "rejected" else "",
            "outcome": o["outcome"], "reason": o["reason"], "finished_at": o["t"], "expected": f["expect"],
            "as_expected": f["expect"] == o["outcome"],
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
        "refusals_by_reason": dict(collections.Counter(r["reason_code"] or r["event"]
                                                       for r in record["refusals"]).most_common()),
        "make_way_moves": len(record["make_way"]),
        "min_arm_arm_distance": _finite(float(np.min(distances))) if len(distances) else None,
        "min_arm_arm_distance_monitor": _finite(safety.get("min_arm_arm_distance_ever")),
        "min_time_margin_monitor": _finite(safety.get("min_time_margin_ever")),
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
            f"max {_fmt(t['planning_ms_max'], '.1f')} ms. Refused or failed attempts: {t['refused_attempts']}; "
            f"make-way moves home: {t['make_way_moves']}.",
            f"Minimum arm-arm distance: {_fmt(t['min_arm_arm_distance'], '.3f')} m over {t['recorded_states']} "
            f"recorded joint states, {_fmt(t['min_arm_arm_distance_monitor'], '.3f')} m by the safety monitor; "
            f"closest in time: {_fmt(t['min_time_margin_monitor'], '.2f', 'more than 0.3')} s. "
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
        lines += ["", "Refused or failed attempts, by reason code:", ""]
        lines += [f"- {count} × {reason}" for reason, count in t["refusals_by_reason"].items()]
    lines += ["", "Columns: *refused* counts the goal's attempts that were refused or whose execution failed (its "
              "`refused` and `failed` events), *plan ms* the time Plan took in the last committed attempt, *reworks* the stretches Rework "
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

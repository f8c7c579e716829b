"""What the whole-cell benchmarks (e2e_benchmark, soak, scale_benchmark) share: random reachable goals, one run of
launch/two_arms.launch (or, given a configuration, launch/cell.launch) on them through the cell's one client (multi_arm_planner.cell_client.CellClient), what
happened to every goal read from its GoalEvents, and the checks made on a run.

A run is a worker process (this file, run as a script): rospy allows one node per process, and every run gets a
fresh cell with its own private roscore and ROS_HOME. The worker sets the parameters it was given (e.g. a simulated
controller's lateness), submits the goals (all up front, or keeping at most `window` of them unfinished; submit_goal
answers each goal's id), changes speed scalings on schedule, samples the commander process's resident memory, and
stops when every goal has its final event; then it reads the safety monitor's verdict on /two_arms/safety and hands
the events of its goals (as plain records, see `event_record`), and the arms' joint states if asked, to the report.
"""
import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
ARMS = ["left_arm", "right_arm"]  # the default cell's
OUTCOMES = ("reached", "rejected", "discarded", "cleared", "expired")  # goal_events.OUTCOMES, ROS-free here
Z_MIN = 0.15
STALL_S = 300.0  # a run in which no goal was sent and none finished for this long is stuck (or its commander died)


def machine():
    return f"{platform.node()} ({os.cpu_count()} cores)"


# ---- goal generation (main process) -----------------------------------------------------------------------------
def sample_goals(cell, count, seed):
    """`count` random goals [{"arm", "q", "T"}], from the arms in turn (ARMS order): a joint state uniform within
    the limits, valid for the whole cell with the other arm at home, tool above Z_MIN, and its FK pose reachable by
    a naive plan from home. Returns (goals, tries: how many states were sampled and why they were turned down)."""
    rng = np.random.default_rng(seed)
    limits = {arm: np.array(cell.joint_limits(arm))[:, :2] for arm in ARMS}
    slices = {arm: cell.arm_slice(arm) for arm in ARMS}
    tries = dict.fromkeys(("sampled", "invalid", "low", "unreachable"), 0)
    goals = []
    while len(goals) < count:
        arm = ARMS[len(goals) % len(ARMS)]
        tries["sampled"] += 1
        q = rng.uniform(limits[arm][:, 0], limits[arm][:, 1])
        full = cell.home.copy()
        full[slices[arm]] = q
        if not cell.check(full):
            tries["invalid"] += 1
            continue
        T = cell.fk(arm, q)
        if T[2, 3] <= Z_MIN:
            tries["low"] += 1
            continue
        if not cell.naive_plan(arm, cell.home[slices[arm]], T, 0.0, 1.0).success:
            tries["unreachable"] += 1
            continue
        goals.append({"arm": arm, "q": q.tolist(), "T": np.asarray(T).tolist()})
    return goals, tries


# ---- one run (worker process, its own rospy node and private roscore) ---------------------------------------------
def read_rss_mb(pid):
    """The process's resident set size (VmRSS of /proc/<pid>/status) in MB, or None when it has gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except FileNotFoundError:
        return None
    return None


def inner_rests(points):
    """{"inner_rests": the points between the first and the last at rest, "waits": those of them held (the next or
    the one before at rest at the same positions: the arm waiting for another)} of a JointTrajectory's points."""
    rest = [not any(p.velocities) and not any(p.accelerations) for p in points]
    held = [0 < i < len(points) - 1 and rest[i] and any(rest[k] and points[k].positions == points[i].positions
                                                        for k in (i - 1, i + 1)) for i in range(len(points))]
    return {"inner_rests": sum(rest[1:-1]), "waits": sum(held)}


def event_record(e, cell):
    """A GoalEvent message as a JSON-able record (of a committed trajectory only its times and end points, in the
    arm's joint order of `cell`)."""
    record = {"id": e.goal_id, "event": e.event, "arm": e.arm, "attempt": e.attempt, "code": e.reason_code,
              "reason": e.reason, "planning_time": e.planning_time, "estimate": e.estimate, "reworks": e.reworks,
              "stamp": e.header.stamp.to_sec()}
    if e.event == "late":
        record["end_time"] = e.end_time.to_sec()
    if e.event == "committed" and e.trajectory.points:
        column = {name: i for i, name in enumerate(e.trajectory.joint_names)}
        order = [column[name] for name in cell.arm_joint_names(e.arm)]
        record.update(start_time=e.start_time.to_sec(), end_time=e.end_time.to_sec(),
                      q_start=[e.trajectory.points[0].positions[i] for i in order],
                      q_end=[e.trajectory.points[-1].positions[i] for i in order],
                      **inner_rests(e.trajectory.points))
    return record


def worker(job_in, job_out):
    import xmlrpc.client

    import rosgraph
    import rospy

    from multi_arm_planner import Cell
    from multi_arm_planner.cell_client import CellClient
    from multi_arm_planner.ros_launch import PrivateRos

    with open(job_in) as f:
        job = json.load(f)
    goals = job["goals"]  # [(assign_to, 4x4)]
    window = job["window"]  # at most this many goals sent and unfinished; 0: every goal up front
    os.environ["ROS_HOME"] = job["ros_home"]
    n = len(goals)
    result = {"run": job["run"], "goals": n}

    with PrivateRos() as ros:
        ns = job["ns"]
        if job["config"]:
            ros.launch("cell.launch", f"config:={job['config']}", f"ns:={ns.strip('/')}", *job["launch_args"])
        else:
            ros.launch("two_arms.launch", *job["launch_args"])
        rospy.init_node("cell_run_client", anonymous=True, disable_signals=True)
        cell = Cell.load(job["config"])  # None: the default cell
        client = CellClient.for_cell(cell, ns)
        missing = client.wait_ready(timeout=90.0)
        if missing:
            raise RuntimeError(f"the cell did not come up within 90 s ({missing})")
        for name, value in job["controller_params"].items():
            rospy.set_param(name, value)
        time.sleep(0.3 if job["controller_params"] else 0.0)  # the controllers' parameter caches see the change
        changes = sorted(job["speed_changes"])  # [s after the first goal, arm, speed scaling]
        start = client.counters()
        # The node's own answer to who it is (XML-RPC getPid), so the memory sampled is the commander's.
        caller = rospy.get_name()
        commander = f"{ns}/dual_commander"
        pid = xmlrpc.client.ServerProxy(rosgraph.Master(caller).lookupNode(commander)).getPid(caller)[2]

        t0 = time.time()
        ids, last_done, last_progress, last_sample, last_print = [], -1, t0, -math.inf, 0.0
        rss = []  # [s since the first goal, MB, goals finished]
        timed_out = stalled = False
        while True:
            done = sum(1 for g in ids if client.outcome(g))  # final events so far, rejects included
            now = time.time()
            if now - last_sample >= job["rss_period"]:
                rss.append([now - t0, read_rss_mb(pid), done])
                last_sample = now
            if len(ids) == n and done == n:
                t_end = now
                break
            batch = n - len(ids) if not window else max(0, min(n - len(ids), window - (len(ids) - done)))
            for assign_to, T in goals[len(ids):len(ids) + batch]:
                ids.append(client.send(np.asarray(T), assign_to))
            while changes and now - t0 >= changes[0][0]:
                _, arm, scale = changes.pop(0)
                rospy.set_param(f"{ns}/{arm}_controller_sim/speed_scaling", float(scale))
            if batch or done != last_done:
                last_progress, last_done = now, done
            if now - last_print > 1.0:
                print(f"\r  {job['run']}: {done}/{n} goals done, {len(ids)} sent, {now - t0:.0f} s", end="",
                      file=sys.stderr, flush=True)
                last_print = now
            timed_out = now - t0 > job["timeout"]
            stalled = now - last_progress > STALL_S
            if timed_out or stalled:
                t_end = now
                break
            time.sleep(0.02)
        print(f"\r  {job['run']}: {done}/{n} goals done in {t_end - t0:.1f} s"
              + (" (TIMED OUT)" if timed_out else f" (STALLED: nothing for {STALL_S:.0f} s)" if stalled else "")
              + " " * 20, file=sys.stderr, flush=True)
        # The status (10 Hz) catches up with the last outcomes; then the safety monitor's verdict published after.
        client.wait_until(lambda: sum(client.counters()[k] - start[k] for k in OUTCOMES) >= len(ids), 3.0)
        safety = client.wait_safety_after(time.monotonic() + 0.2, timeout=5.0) or client.safety()[0]
        rss.append([time.time() - t0, read_rss_mb(pid), done])
        counters = client.counters()
        mine = set(ids)
        result.update(
            t0=t0, wall_s=t_end - t0, timed_out=timed_out or stalled, stalled=stalled, ids=ids, window=window,
            launch_args=job["launch_args"],
            counters={k: counters[k] - start[k] for k in ("received",) + OUTCOMES},
            reworks_counter=counters["reworks"], queue_left=len(client.status().queue),
            collisions=safety.collisions, last_collision=safety.last_collision,
            min_arm_arm_distance_ever=safety.min_arm_arm_distance_ever,
            min_time_margin_ever=safety.min_time_margin_ever, commander_pid=pid, rss=rss,
            events=[event_record(e, cell) for e in client.events() if e.goal_id in mine],
            # Every arm's committed and re-timed motions, make-way moves (goal 0) included.
            motions=[event_record(e, cell) for e in client.events() if e.event in ("committed", "late")],
            controller_params=job["controller_params"], arms=cell.arms,
        )
        if job["record_joints"]:
            result["joints"] = {arm: [[t for t, _ in h], [q.tolist() for _, q in h]]
                                for arm in cell.arms for h in [client.joint_history(arm)]}
        rospy.signal_shutdown("cell_run: run done")
    with open(job_out, "w") as f:
        json.dump(result, f)


def run_cell(name, goals, tmp, launch_args=(), window=0, timeout=None, rss_period=2.0, controller_params=None,
             speed_changes=(), record_joints=False, config=None):
    """Runs one worker process on the goals [(assign_to, T)] in a fresh cell (two_arms.launch with `launch_args`;
    given a configuration file `config`, cell.launch with it, in namespace /<name>); returns its result dict. window: at most this many goals unfinished at a time (0: all sent up front);
    timeout: seconds (default 120 + 10 per goal); rss_period: seconds between samples of the commander's RSS;
    controller_params: {parameter: value} set before the first goal (e.g. a simulated controller's
    start_latency); speed_changes: [(s after the first goal, arm, speed scaling)] for the simulated controllers;
    record_joints: the result's "joints" holds every arm's joint states {arm: [stamps, positions]}."""
    ros_home = os.path.join(tmp, f"ros_home_{name}")
    os.makedirs(ros_home, exist_ok=True)
    job_in, job_out = os.path.join(tmp, f"{name}_in.json"), os.path.join(tmp, f"{name}_out.json")
    with open(job_in, "w") as f:
        json.dump({"run": name, "goals": goals, "launch_args": list(launch_args), "ros_home": ros_home,
                   "config": config, "ns": f"/{name}" if config else "/two_arms",
                   "window": window, "rss_period": rss_period, "controller_params": dict(controller_params or {}),
                   "speed_changes": [list(c) for c in speed_changes], "record_joints": bool(record_joints),
                   "timeout": timeout or 120.0 + 10.0 * len(goals)}, f)
    proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker-in", job_in, "--worker-out", job_out])
    try:
        rc = proc.wait()
    except BaseException:  # Ctrl-C reaches the worker too (same process group); give it time to stop the cell
        try:
            proc.wait(timeout=40)
        except subprocess.TimeoutExpired:
            proc.kill()
        raise
    if rc != 0 or not os.path.exists(job_out):
        sys.exit(f"{os.path.basename(sys.argv[0])}: the {name} run failed (exit code {rc})")
    return kept_run(tmp, name)


def kept_run(tmp, name):
    """The result dict of run `name` as run_cell wrote it in `tmp` (a benchmark's --keep)."""
    with open(os.path.join(tmp, f"{name}_out.json")) as f:
        return json.load(f)


# ---- what the events say (pure) -----------------------------------------------------------------------------------
def of_kind(events, *kinds):
    return [e for e in events if e["event"] in kinds]


def by_code(events):
    """{reason_code: [count, an example reason]} of the events, most frequent first."""
    counts = {}
    for e in events:
        entry = counts.setdefault(e["code"] or "(none)", [0, e["reason"]])
        entry[0] += 1
    return dict(sorted(counts.items(), key=lambda kv: -kv[1][0]))


def analyse(r):
    """Latencies, reworks, estimate misses and failed attempts of a run, from its goals' events (make-way moves,
    goal_id 0, are not the run's goals and not among them)."""
    events = r["events"]
    committed = of_kind(events, "committed")
    ms = [e["planning_time"] * 1e3 for e in committed]
    # Every plan Plan found was judged against its estimate: it missed it when it overran (committed with a later
    # start, reason_code overrun, or refused as an overrun when that later start conflicted).
    planned = of_kind(events, "planned")
    refused = of_kind(events, "refused")
    misses = [e for e in refused + committed if e["code"] == "overrun"]
    # A refused rework_failed attempt with reworks > 0 ran Rework and it failed; with 0, no time was left to run it.
    failed_rework = [e for e in refused if e["code"] == "rework_failed" and e["reworks"] > 0]
    no_time = [e for e in refused if e["code"] == "rework_failed" and e["reworks"] == 0]
    reworked = [e for e in committed if e["reworks"] > 0]
    reached = of_kind(events, "reached")
    attempts = len(committed) + len(refused)  # every planning attempt ends committed or refused
    return {
        "planned_attempts": len(committed),
        "median_ms": statistics.median(ms) if ms else math.nan,
        "p95_ms": float(np.percentile(ms, 95)) if ms else math.nan,
        "max_ms": max(ms) if ms else math.nan,
        "mean_ms": statistics.fmean(ms) if ms else math.nan,
        "latencies_ms": ms,
        "per_arm_median_ms": {arm: statistics.median([e["planning_time"] * 1e3 for e in committed if e["arm"] == arm])
                              for arm in r.get("arms", ARMS) if any(e["arm"] == arm for e in committed)},
        "reworked_plans": len(reworked), "reworks_total": sum(e["reworks"] for e in committed),
        "rework_fraction": len(reworked) / len(committed) if committed else math.nan,
        "planning_attempts": attempts, "failed_rework_attempts": len(failed_rework),
        "no_time_for_rework_attempts": len(no_time),
        "rework_ran_attempts": len(reworked) + len(failed_rework),
        "rework_ran_fraction": (len(reworked) + len(failed_rework)) / attempts if attempts else math.nan,
        "estimate_judged": len(planned), "estimate_misses": len(misses),
        "estimate_met": (len(planned) - len(misses)) / len(planned) if planned else math.nan,
        "goals_with_a_miss": len({e["id"] for e in misses}),
        "overruns_s": sorted(e["planning_time"] - e["estimate"] for e in misses),
        "retry_reasons": by_code(of_kind(events, "refused", "failed")),
        "not_reached": {f"{kind}: {code}": v for kind in OUTCOMES if kind != "reached"
                        for code, v in by_code(of_kind(events, kind)).items()},
        # Per arm: the committed motions' durations summed, and when its last goal was reached (s after the first
        # goal sent): how the work fell to the arms.
        "moving_s": {arm: sum(e["end_time"] - e["start_time"] for e in committed if e["arm"] == arm and "end_time" in e)
                     for arm in r.get("arms", ARMS) if any(e["arm"] == arm for e in committed)},
        "motions_with_inner_rests": sum(1 for e in committed if e.get("inner_rests")),
        "motions_stopping_not_to_wait": sum(1 for e in committed if e.get("inner_rests", 0) > e.get("waits", 0)),
        "last_reached_s": {arm: max(e["stamp"] for e in reached if e["arm"] == arm) - r["t0"]
                           for arm in r.get("arms", ARMS) if "t0" in r and any(e["arm"] == arm for e in reached)},
        "reached_per_min": r["counters"]["reached"] / r["wall_s"] * 60.0 if r["wall_s"] > 0 else math.nan,
        "outcomes_per_min": sum(r["counters"][k] for k in OUTCOMES) / r["wall_s"] * 60.0 if r["wall_s"] > 0 else 0,
    }


def wait_then_go(cell, committed, joints, known_until, step=0.05, dt=0.01):
    """The simple alternative to a reworked motion (`committed`: its event record): the arm holds its start from
    the motion's start time, `step` by `step` longer, then moves straight to its end (the cell's time
    parameterization); the first such motion free of the other arms as they really moved (`joints`: the run's
    joint states {arm: [stamps, positions]}) up to `known_until` {arm: time} — the end of what they had committed
    when the plan was made — and resting where they were then after it (what came later was not known to the
    plan), checked every `dt` up to the later of the two arrivals (the arm rests at its end meanwhile). Its
    arrival time, or None when no wait until the others are at rest is free."""
    arm = committed["arm"]
    q0, q1 = np.array(committed["q_start"]), np.array(committed["q_end"])
    start, arrival = committed["start_time"], committed["end_time"]
    straight = cell.time_parameterize(arm, np.array([q0, q1]))
    others = {o: (np.array(joints[o][0]), np.array(joints[o][1]), known_until[o]) for o in ARMS if o != arm}
    at_rest = max(until for _, _, until in others.values())
    sl = cell.arm_slice(arm)
    for wait in np.arange(0.0, max(at_rest - start, 0.0) + step, step):
        moves_at = start + wait
        times = np.arange(start, max(arrival, moves_at + straight.duration) + dt, dt)
        states = np.tile(cell.home, (len(times), 1))
        for o, (stamps, positions, until) in others.items():
            seen = np.minimum(times, until)
            states[:, cell.arm_slice(o)] = np.column_stack([np.interp(seen, stamps, positions[:, j])
                                                           for j in range(positions.shape[1])])
        straight.start_time = moves_at
        states[:, sl] = [straight.sample(t) for t in times]  # q0 before it moves, q1 after
        if all(cell.check_many(states)):
            return moves_at + straight.duration
    return None


def reworked_against_waiting(cell, r):
    """[(goal id, reworked duration / wait-then-go duration, both from the motion's start)] of the run's committed
    plans with a reworked stretch whose simple alternative (wait_then_go, the others known as far as their motions
    committed or re-timed by the time of the commit reach: the run's "motions") is free."""
    out = []
    for e in of_kind(r["events"], "committed"):
        if e["reworks"] > 0 and "q_start" in e:
            known = {o: max([x["end_time"] for x in r["motions"] if x["arm"] == o and x["stamp"] <= e["stamp"]],
                            default=e["start_time"])
                     for o in ARMS if o != e["arm"]}
            alternative = wait_then_go(cell, e, r["joints"], known)
            if alternative is not None:
                out.append((e["id"], (e["end_time"] - e["start_time"]) / (alternative - e["start_time"])))
    return out


def _recorded_motion(cell, arm, joints, start, end):
    """`arm`'s motion as its joint states {arm: [stamps, positions]} recorded it from `start` to `end` (a
    Trajectory through every sample, velocities and accelerations by finite differences, at rest at both ends),
    or where it was at `start` when it did not move then."""
    stamps, positions = np.array(joints[arm][0]), np.array(joints[arm][1])
    inside = (stamps >= start) & (stamps <= end)
    if inside.sum() < 3:
        return positions[min(np.searchsorted(stamps, start), len(stamps) - 1)]
    t, q = stamps[inside], positions[inside]
    v = np.gradient(q, t, axis=0)
    a = np.gradient(v, t, axis=0)
    v[[0, -1]] = a[[0, -1]] = 0.0
    from multi_arm_planner.trajectory import Trajectory
    return Trajectory(cell.arm_joint_names(arm), t - t[0], q, t[0], v, a)


def _last_motion(r, arm, began):
    """(where `arm`'s last motion committed by clock time `began` ends, when its motions known then end: a re-timing
    (`late`) may have moved that), or (None, None)."""
    known = [m for m in r["motions"] if m["arm"] == arm and m["stamp"] <= began]
    committed = [m for m in known if m["event"] == "committed"]
    if not committed:
        return None, None
    return np.array(max(committed, key=lambda m: m["end_time"])["q_end"]), max(m["end_time"] for m in known)


def replay_failed_reworks(cell, r, goals, planner="birrt", budget=5.0):
    """An oracle for the run's refused attempts whose Rework failed (or had no time): each request made again
    offline, Plan given `budget` seconds (the deadline too), against the other arms as they really moved (their
    joint states) until their last motion committed by the attempt's start ended, parked there after it; the arm
    from where and when its last motion committed by then ends (plus the run's pipeline gap). `goals`: {goal id: 4x4
    pose}. [(goal id, a plan was found, its planning seconds, the Planner's error code when not)]: a request none is
    found for with several times the time did not fail for want of time alone (which does not prove that none
    exists)."""
    from multi_arm_planner.planner import Planner
    out, gaps = [], {}
    for arm in r.get("arms", ARMS):  # the gap between an arm's motion and the next one committed while it ran
        mine = sorted((m for m in r["motions"] if m["arm"] == arm and m["event"] == "committed"),
                      key=lambda m: m["start_time"])
        between = [b["start_time"] - a["end_time"] for a, b in zip(mine, mine[1:]) if b["stamp"] < a["end_time"]]
        gaps[arm] = statistics.median(between) if between else 0.0
    for e in of_kind(r["events"], "refused"):
        if e["code"] != "rework_failed":
            continue
        began = e["stamp"] - e["planning_time"]
        arm = e["arm"]
        start, free_at = _last_motion(r, arm, began)
        start = cell.home[cell.arm_slice(arm)] if start is None else start
        free_at = free_at if free_at is not None and free_at > began else None
        now = time.monotonic()
        shift = now - began  # the replay's clock runs from the attempt's start
        world = {}
        for other in r.get("arms", ARMS):
            if other == arm:
                continue
            _, ends = _last_motion(r, other, began)
            motion = _recorded_motion(cell, other, r["joints"], began, began if ends is None else ends)
            if hasattr(motion, "start_time"):
                motion.start_time += shift
            world[other] = motion
        result = Planner(cell, planner=planner, budget=budget).plan(
            arm, start, np.asarray(goals[e["id"]]), world, now=now, min_estimate=budget,
            earliest_start=None if free_at is None else free_at + shift + gaps[arm])
        out.append((e["id"], result.trajectory is not None, result.planning_time, result.error))
    return out


# ---- checks on a run (pure) ---------------------------------------------------------------------------------------
def accounting(ids, counters, events, queue_left):
    """Whether each goal sent (`ids`, as submit_goal answered them) ended in exactly one outcome: the counters add up
    (received == sent == reached + rejected + discarded + cleared + expired), every id has exactly one final event
    among `events` (event records), and none is left in the queue. Returns {"ok", "problems": [text], "missing":
    [ids], "several": [ids]}."""
    finals = {}
    for e in of_kind(events, *OUTCOMES):
        finals[e["id"]] = finals.get(e["id"], 0) + 1
    missing = [i for i in ids if i not in finals]
    several = [i for i in ids if finals.get(i, 0) > 1]
    finished = sum(counters[k] for k in OUTCOMES)
    problems = []
    if len(set(ids)) != len(ids):
        problems.append(f"{len(ids) - len(set(ids))} ids answered twice")
    if counters["received"] != len(ids):
        problems.append(f"received {counters['received']} of {len(ids)} goals sent")
    if finished != counters["received"]:
        problems.append(f"the outcome counters add up to {finished}, not the {counters['received']} received")
    if missing:
        problems.append(f"{len(missing)} goals without a final event (first: {missing[:5]})")
    if several:
        problems.append(f"{len(several)} goals with more than one final event (first: {several[:5]})")
    if queue_left:
        problems.append(f"{queue_left} goals left in the queue")
    return {"ok": not problems, "problems": problems, "missing": missing, "several": several}


def trend(xs, ys):
    """How ys (measured at xs, in order) moved over a run: the medians of the first and the last quarter, their
    difference and ratio, and the least-squares slope dy/dx. None with fewer than 4 points (a quarter holds one)."""
    if len(ys) < 4:
        return None
    quarter = len(ys) // 4
    first, last = statistics.median(ys[:quarter]), statistics.median(ys[-quarter:])
    slope = float(np.polyfit(xs, ys, 1)[0]) if len(set(xs)) > 1 else 0.0
    return {"points": len(ys), "first_quarter_median": first, "last_quarter_median": last, "change": last - first,
            "ratio": last / first if first else math.nan, "slope": slope}


def growth_verdict(rss, latency, max_rss_growth_mb=20.0, max_latency_ratio=2.0):
    """No growth over a run, from the trends (see `trend`) of the RSS (MB) and the planning latency (ms): memory
    passes when the last quarter's median RSS is less than max_rss_growth_mb above the first's, latency when the
    last quarter's median is below max_latency_ratio times the first's. {"memory", "latency", "ok"}: each True or
    False, or None when a trend had too few points to judge; "ok" is False when either failed, else None when either
    was not judged, else True."""
    memory = None if rss is None else rss["change"] < max_rss_growth_mb
    speed = None if latency is None else (latency["last_quarter_median"]
                                          < max_latency_ratio * latency["first_quarter_median"])
    ok = False if False in (memory, speed) else None if None in (memory, speed) else True
    return {"memory": memory, "latency": speed, "ok": ok}


# ---- reporting ----------------------------------------------------------------------------------------------------
def verdict(ok, miss):
    return "met" if ok else f"**missed** ({miss})"


def grouped(counts):
    """'code ×N (e.g. reason); ...' of by_code's counts."""
    return "; ".join(f"{k} ×{n}" + (f" (e.g. {reason[:120]})" if reason else "") for k, (n, reason) in counts.items())


def run_paragraph(name, r, x):
    """A run's outcomes, planning, reworks, estimate misses and safety (r: the worker's result, x: analyse(r)), as
    markdown lines."""
    c = r["counters"]
    lines = [f"**{name}** — {r['goals']} goals, {r['wall_s']:.1f} s wall"
             + (" (**timed out**)" if r["timed_out"] else "") + ": "
             + ", ".join(f"{k} {c[k]}" for k in ("received",) + OUTCOMES)
             + f"; {r['queue_left']} left in the queue. {x['planning_attempts']} planning attempts, "
               f"{x['planned_attempts']} committed. Reworks: {x['reworks_total']} stretches in "
               f"{x['reworked_plans']} committed plans (commander counter {r['reworks_counter']}), plus "
               f"{x['failed_rework_attempts']} attempts whose Rework failed and {x['no_time_for_rework_attempts']} "
               f"refused with no time left to run one. Latency median {x['median_ms']:.1f} ms, p95 "
               f"{x['p95_ms']:.1f} ms, max {x['max_ms']:.1f} ms. Estimate misses: {x['estimate_misses']} attempts of "
               f"{x['goals_with_a_miss']} goals"
             + (f" (overruns {', '.join(f'{o * 1e3:.1f}' for o in x['overruns_s'][-5:])} ms, largest last)"
                if x["overruns_s"] else "")
             + f". Safety: {r['collisions']} collisions, min arm-arm distance ever "
               f"{r['min_arm_arm_distance_ever']:.3f} m" + (f", last {r['last_collision']!r}"
                                                           if r["last_collision"] else "") + "."]
    if x["retry_reasons"]:
        lines.append("  Failed attempts (retried or final), by reason code: " + grouped(x["retry_reasons"]) + ".")
    if x["not_reached"]:
        lines.append("  Goals not reached: " + grouped(x["not_reached"]) + ".")
    return lines


def main():
    parser = argparse.ArgumentParser(description="worker process of run_cell (not for direct use)")
    parser.add_argument("--worker-in", required=True)
    parser.add_argument("--worker-out", required=True)
    args = parser.parse_args()
    try:
        worker(args.worker_in, args.worker_out)
    except KeyboardInterrupt:  # the cell is stopped already (PrivateRos' exit); the parent reports it
        sys.exit(130)


if __name__ == "__main__":
    main()

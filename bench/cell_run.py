"""What the whole-cell benchmarks (e2e_benchmark, soak) share: random reachable goals, one run of
launch/two_arms.launch on them, the outcomes read from the commander's status, its log file parsed, and the checks
made on a run.

A run is a worker process (this file, run as a script): rospy allows one node per process, and every run gets a
fresh cell with its own private roscore and ROS_HOME. The worker sends the goals (all up front, or keeping at most
`window` of them unfinished), collects each goal's outcome entry "id: outcome (reason)" from the arms' goals_list,
samples the commander process's resident memory, and stops when every goal has an outcome; then it reads the safety
monitor's verdict on /two_arms/safety and the commander's log file.
"""
import argparse
import glob
import json
import math
import os
import platform
import re
import statistics
import subprocess
import sys
import threading
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
ARMS = ["left_arm", "right_arm"]
OUTCOMES = ("reached", "rejected", "discarded", "cleared", "expired")
Z_MIN = 0.15
COMMANDER = "/two_arms/dual_commander"
STALL_S = 300.0  # a run in which no goal was sent and none finished for this long is stuck (or its commander died)

PLANNED = re.compile(r"\[commander\] (\w+): goal (\d+) planned in ([\d.]+) ms, (\d+) rework\(s\), starts in (-?[\d.]+) s")
MISSED = re.compile(r"\[commander\] goal (\d+): planning took ([\d.]+) s longer than estimated")
RETRY = re.compile(r"\[commander\] goal (\d+): (.*)$")
ENTRY = re.compile(r"^(\d+): (\w+)(?: \((.*)\))?$")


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


def worker(job_in, job_out):
    import xmlrpc.client

    import rosgraph
    import rospy
    from geometry_msgs.msg import PoseStamped

    from multi_arm_planner.goal_input import quaternion_from_matrix
    from multi_arm_planner.msg import DualCommanderStatus, GoalPose, SafetyStatus
    from multi_arm_planner.ros_launch import PrivateRos

    with open(job_in) as f:
        job = json.load(f)
    goals = job["goals"]  # [(assign_to, 4x4)]
    window = job["window"]  # at most this many goals sent and unfinished; 0: every goal up front
    ros_home = job["ros_home"]
    os.environ["ROS_HOME"] = ros_home
    n = len(goals)
    result = {"run": job["run"], "goals": n}

    lock = threading.Lock()
    state = {"status": None, "status_t": 0.0, "safety": None, "safety_t": 0.0}
    outcomes = {}  # goal id -> (arm, outcome, reason), as first seen
    entries = {}   # goal id -> every distinct outcome entry seen for it (one, unless it was given two outcomes)
    repeated = set()  # goal ids listed twice in one arm's goals_list of one status message

    def on_status(msg):
        with lock:
            state["status"], state["status_t"] = msg, time.time()
            for s in list(msg.arms) or [msg.left_arm, msg.right_arm]:
                listed = set()
                for entry in s.goals_list:
                    m = ENTRY.match(entry)
                    if not m:
                        continue
                    gid = int(m.group(1))
                    if gid in listed:
                        repeated.add(gid)
                    listed.add(gid)
                    # A goal rejected before any arm took it is listed by every arm it was for: one entry, same text.
                    entries.setdefault(gid, set()).add(entry)
                    if gid not in outcomes:
                        outcomes[gid] = (s.arm, m.group(2), m.group(3) or "")

    def on_safety(msg):
        with lock:
            state["safety"], state["safety_t"] = msg, time.time()

    def get(key):
        with lock:
            return state[key], state[key + "_t"]

    def goal_msg(assign_to, T):
        T = np.asarray(T)
        msg = GoalPose()
        msg.pose = PoseStamped()
        msg.pose.header.frame_id = "world"
        msg.pose.header.stamp = rospy.Time.now()
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (float(v) for v in T[:3, 3])
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_from_matrix(T[:3, :3])
        msg.assign_to = assign_to
        msg.priority = 0
        return msg

    with PrivateRos() as ros:
        ros.launch("two_arms.launch", *job["launch_args"])
        rospy.init_node("cell_run_client", anonymous=True, disable_signals=True)
        rospy.Subscriber(f"{COMMANDER}/status", DualCommanderStatus, on_status, queue_size=50)
        rospy.Subscriber("/two_arms/safety", SafetyStatus, on_safety, queue_size=20)
        pub = rospy.Publisher(f"{COMMANDER}/goal_pose", GoalPose, queue_size=(window or n) + 10)
        deadline = time.time() + 90
        while True:
            s, _ = get("status")
            if (s is not None and all(a.status == "idle" for a in s.arms) and get("safety")[0] is not None
                    and pub.get_num_connections() > 0):
                break
            if time.time() > deadline:
                raise RuntimeError(f"the cell did not come up within 90 s (last status: {s})")
            time.sleep(0.05)
        time.sleep(0.5)  # let the connections settle both ways
        start = {k: getattr(get("status")[0], k) for k in ("received",) + OUTCOMES}
        base = start["received"]  # goal ids: base + 1, base + 2, ...
        # The node's own answer to who it is (XML-RPC getPid), so the memory sampled is the commander's.
        caller = rospy.get_name()
        pid = xmlrpc.client.ServerProxy(rosgraph.Master(caller).lookupNode(COMMANDER)).getPid(caller)[2]

        t0 = time.time()
        sent, last_done, last_progress, last_sample, last_print = 0, -1, t0, -math.inf, 0.0
        rss = []  # [s since the first goal, MB, goals finished]
        timed_out = stalled = False
        while True:
            s, ts = get("status")
            done = sum(getattr(s, k) - start[k] for k in OUTCOMES)  # outcomes so far, rejects included
            now = time.time()
            if now - last_sample >= job["rss_period"]:
                rss.append([now - t0, read_rss_mb(pid), done])
                last_sample = now
            if sent == n and s.received - base >= n and done >= n:
                t_end = ts
                break
            batch = n - sent if not window else max(0, min(n - sent, window - (sent - done)))
            for assign_to, T in goals[sent:sent + batch]:
                pub.publish(goal_msg(assign_to, T))
            sent += batch
            if batch or done != last_done:
                last_progress, last_done = now, done
            if now - last_print > 1.0:
                print(f"\r  {job['run']}: {done}/{n} goals done, {s.received - base} received, "
                      f"{now - t0:.0f} s", end="", file=sys.stderr, flush=True)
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
        # The safety monitor's verdict: a message published after the last outcome.
        t_check = time.time()
        while get("safety")[1] < t_check + 0.2 and time.time() < t_check + 5.0:
            time.sleep(0.05)
        rss.append([time.time() - t0, read_rss_mb(pid), done])
        safety, _ = get("safety")
        s, _ = get("status")
        with lock:
            several = {str(k): sorted(v) for k, v in sorted(entries.items()) if len(v) > 1 or k in repeated}
            seen = {str(k): v for k, v in sorted(outcomes.items())}
        result.update(
            wall_s=t_end - t0, timed_out=timed_out or stalled, stalled=stalled, base_id=base, sent=sent,
            window=window, launch_args=job["launch_args"],
            counters={k: getattr(s, k) - start[k] for k in ("received",) + OUTCOMES},
            reworks_counter=s.reworks, queue_left=len(s.queue),
            collisions=safety.collisions, last_collision=safety.last_collision,
            min_arm_arm_distance_ever=safety.min_arm_arm_distance_ever,
            outcomes=seen, several_outcomes=several, commander_pid=pid, rss=rss,
        )
        rospy.signal_shutdown("cell_run: run done")
    logs = sorted(glob.glob(os.path.join(ros_home, "multi_arm_planner", "*.log")))
    result["log_files"] = logs
    result["log"] = []
    for path in logs:
        with open(path) as f:
            result["log"] += f.read().splitlines()
    with open(job_out, "w") as f:
        json.dump(result, f)


def run_cell(name, goals, tmp, launch_args=(), window=0, timeout=None, rss_period=2.0):
    """Runs one worker process on the goals [(assign_to, T)] in a fresh cell (two_arms.launch with `launch_args`);
    returns its result dict. window: at most this many goals unfinished at a time (0: all sent up front);
    timeout: seconds (default 120 + 10 per goal); rss_period: seconds between samples of the commander's RSS."""
    ros_home = os.path.join(tmp, f"ros_home_{name}")
    os.makedirs(ros_home, exist_ok=True)
    job_in, job_out = os.path.join(tmp, f"{name}_in.json"), os.path.join(tmp, f"{name}_out.json")
    with open(job_in, "w") as f:
        json.dump({"run": name, "goals": goals, "launch_args": list(launch_args), "ros_home": ros_home,
                   "window": window, "rss_period": rss_period,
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
    with open(job_out) as f:
        return json.load(f)


# ---- the commander's log ------------------------------------------------------------------------------------------
def generic(reason):
    """A failure reason with its numbers replaced by #, so equal reasons group (joint names keep their digits)."""
    return re.sub(r"(?<![\w.])-?\d+(\.\d+)?(e-?\d+)?(?![\w])", "#", reason)[:140]


def parse_log(lines, first, last):
    """The commander's log lines about goals first..last, in log order: (committed plans [{"arm", "goal", "ms",
    "reworks", "starts_in"}], estimate misses [{"goal", "overrun_s"}], other failed attempts [(goal, reason)])."""
    planned, misses, failed = [], [], []
    for line in lines:
        m = PLANNED.search(line)
        if m and first <= int(m.group(2)) <= last:
            planned.append({"arm": m.group(1), "goal": int(m.group(2)), "ms": float(m.group(3)),
                            "reworks": int(m.group(4)), "starts_in": float(m.group(5))})
            continue
        m = MISSED.search(line)
        if m and first <= int(m.group(1)) <= last:
            misses.append({"goal": int(m.group(1)), "overrun_s": float(m.group(2))})
            continue
        m = RETRY.search(line)
        if m and first <= int(m.group(1)) <= last:  # Dispatch's "goal N: <why this attempt failed>"
            failed.append((int(m.group(1)), m.group(2)))
    return planned, misses, failed


def analyse(r):
    """Latencies, reworks and estimate misses from the run's commander log lines."""
    planned, misses, failed = parse_log(r["log"], r["base_id"] + 1, r["base_id"] + r["goals"])
    other_retries = {}
    for _goal, reason in failed:
        other_retries[generic(reason)] = other_retries.get(generic(reason), 0) + 1
    ms = [p["ms"] for p in planned]
    # Attempts that produced a plan and were judged against the estimate: the committed ones ("planned in"), the
    # overruns, and the ones that lost the commit race afterwards (their planning met the estimate).
    lost = sum(v for k, v in other_retries.items() if k.startswith(("another arm committed", "the plan's start time")))
    judged = len(planned) + len(misses) + lost
    reworked = [p for p in planned if p["reworks"] > 0]
    # Every planning attempt: the committed ones, and every failed one except execution failures (those were
    # committed first). Rework ran in the committed plans with reworks and in every attempt whose rework failed.
    failed_rework = sum(v for k, v in other_retries.items() if k.startswith("rework failed"))
    attempts = len(planned) + len(misses) + sum(v for k, v in other_retries.items()
                                                if not k.startswith("execution failed"))
    return {
        "planned_attempts": len(planned),
        "median_ms": statistics.median(ms) if ms else math.nan,
        "p95_ms": float(np.percentile(ms, 95)) if ms else math.nan,
        "max_ms": max(ms) if ms else math.nan,
        "mean_ms": statistics.fmean(ms) if ms else math.nan,
        "per_arm_median_ms": {arm: statistics.median([p["ms"] for p in planned if p["arm"] == arm])
                              for arm in ARMS if any(p["arm"] == arm for p in planned)},
        "reworked_plans": len(reworked), "reworks_total": sum(p["reworks"] for p in planned),
        "rework_fraction": len(reworked) / len(planned) if planned else math.nan,
        "planning_attempts": attempts, "failed_rework_attempts": failed_rework,
        "rework_ran_attempts": len(reworked) + failed_rework,
        "rework_ran_fraction": (len(reworked) + failed_rework) / attempts if attempts else math.nan,
        "estimate_judged": judged, "estimate_misses": len(misses),
        "estimate_met": (judged - len(misses)) / judged if judged else math.nan,
        "goals_with_a_miss": len({m["goal"] for m in misses}),
        "overruns_s": sorted(m["overrun_s"] for m in misses),
        "retry_reasons": dict(sorted(other_retries.items(), key=lambda kv: -kv[1])),
        "reached_per_min": r["counters"]["reached"] / r["wall_s"] * 60.0 if r["wall_s"] > 0 else math.nan,
        "outcomes_per_min": sum(r["counters"][k] for k in OUTCOMES) / r["wall_s"] * 60.0 if r["wall_s"] > 0 else 0,
    }


# ---- checks on a run (pure) ---------------------------------------------------------------------------------------
def accounting(sent, base_id, counters, outcomes, several, queue_left):
    """Whether each of the `sent` goals (ids base_id + 1 ... base_id + sent) ended in exactly one outcome: the
    counters add up (received == sent == reached + rejected + discarded + cleared + expired), every id has exactly one
    outcome entry (`outcomes`: id -> its entry; `several`: ids seen with more than one), and none is left in the
    queue. Returns {"ok", "problems": [text], "missing": [ids], "several": [ids]}."""
    ids = range(base_id + 1, base_id + sent + 1)
    listed = {int(k) for k in outcomes}
    twice = {int(k) for k in several}
    missing = [i for i in ids if i not in listed]
    duplicated = [i for i in ids if i in twice]
    finished = sum(counters[k] for k in OUTCOMES)
    problems = []
    if counters["received"] != sent:
        problems.append(f"received {counters['received']} of {sent} goals sent")
    if finished != counters["received"]:
        problems.append(f"the outcome counters add up to {finished}, not the {counters['received']} received")
    if missing:
        problems.append(f"{len(missing)} goals without an outcome entry (first: {missing[:5]})")
    if duplicated:
        problems.append(f"{len(duplicated)} goals with more than one outcome entry (first: {duplicated[:5]})")
    if queue_left:
        problems.append(f"{queue_left} goals left in the queue")
    return {"ok": not problems, "problems": problems, "missing": missing, "several": duplicated}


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


def run_paragraph(name, r, x):
    """A run's outcomes, planning, reworks, estimate misses and safety (r: the worker's result, x: analyse(r)), as
    markdown lines."""
    c = r["counters"]
    reasons = {}
    for _arm, outcome, reason in r["outcomes"].values():
        if outcome != "reached":
            key = f"{outcome}: {generic(reason)}"
            reasons[key] = reasons.get(key, 0) + 1
    lines = [f"**{name}** — {r['goals']} goals, {r['wall_s']:.1f} s wall"
             + (" (**timed out**)" if r["timed_out"] else "") + ": "
             + ", ".join(f"{k} {c[k]}" for k in ("received",) + OUTCOMES)
             + f"; {r['queue_left']} left in the queue. {x['planning_attempts']} planning attempts, "
               f"{x['planned_attempts']} committed. Reworks: {x['reworks_total']} stretches in "
               f"{x['reworked_plans']} committed plans (commander counter {r['reworks_counter']}), plus "
               f"{x['failed_rework_attempts']} attempts whose Rework failed (not timed by the log, not judged "
               f"against the estimate). Latency median {x['median_ms']:.1f} ms, p95 {x['p95_ms']:.1f} ms, "
               f"max {x['max_ms']:.1f} ms. Estimate misses: {x['estimate_misses']} attempts of "
               f"{x['goals_with_a_miss']} goals"
             + (f" (overruns {', '.join(f'{o * 1e3:.1f}' for o in x['overruns_s'][-5:])} ms, largest last)"
                if x["overruns_s"] else "")
             + f". Safety: {r['collisions']} collisions, min arm-arm distance ever "
               f"{r['min_arm_arm_distance_ever']:.3f} m" + (f", last {r['last_collision']!r}"
                                                           if r["last_collision"] else "") + "."]
    if x["retry_reasons"]:
        lines.append("  Failed attempts (retried or final), by reason: "
                     + "; ".join(f"{k} ×{v}" for k, v in x["retry_reasons"].items()) + ".")
    if reasons:
        lines.append("  Goals not reached: " + "; ".join(f"{k} ×{v}" for k, v in reasons.items()) + ".")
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

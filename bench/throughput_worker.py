"""One run of a scenario for bench/throughput_benchmark: a worker process started with one version's environment
(its .ws/devel/setup.bash sourced), so it imports that version's messages and ros_launch and launches that version's
two_arms.launch on a private master with its own ROS_HOME.

It talks to the cell only through what both the current tree and the baseline commit f23621c publish: canopy
objects through edit_environment (until the latched environment topic shows them), goals on
dual_commander/goal_pose in waves (a wave is sent once every goal of the earlier waves has an outcome, from the
status counters), and it records the status (counters, queue, each arm's status and current goal), the joint
states, the safety monitor's messages and, where the topic exists, dual_commander/events. The commander's log
file is copied into the result for the baseline, which has no events. No metric is computed here: the parent does
that (bench/throughput_metrics.py).

CellClient (src/multi_arm_planner/cell_client.py) is the current tree's client, but the baseline has neither it nor
GoalEvent, so this worker subscribes to the shared topics itself.

Usage (by throughput_benchmark only): throughput_worker.py --job in.json --out out.json
"""
import argparse
import glob
import json
import os
import sys
import threading
import time

NS = "/two_arms"
COMMANDER = f"{NS}/dual_commander"
COUNTERS = ("received", "reached", "rejected", "discarded", "cleared", "expired")
OUTCOMES = COUNTERS[1:]
STARTUP_S = 120.0      # for the cell to come up and take the canopy
STATUS_SILENCE_S = 10.0  # without a status message: the commander has stopped


def run(job):
    import rospy
    from geometry_msgs.msg import Pose, PoseStamped
    from sensor_msgs.msg import JointState

    from multi_arm_planner.msg import DualCommanderStatus, Environment, EnvironmentObject, GoalPose, SafetyStatus
    from multi_arm_planner.ros_launch import PrivateRos
    from multi_arm_planner.srv import EditEnvironment, EditEnvironmentRequest
    try:
        from multi_arm_planner.msg import GoalEvent
    except ImportError:  # f23621c: no event topic
        GoalEvent = None

    os.environ["ROS_HOME"] = job["ros_home"]
    lock = threading.Lock()
    rec = {"status": [], "joint_states": {}, "safety": [], "events": []}
    latest = {"status": None, "status_wall": 0.0, "environment": None, "safety": None}

    def on_status(msg):
        sample = {"t": msg.header.stamp.to_sec(),
                  "counters": {k: getattr(msg, k) for k in COUNTERS},
                  "queue": [g.assign_to for g in msg.queue],
                  "arms": {a.arm: {"status": a.status, "current_goal": a.current_goal, "is_moving": a.is_moving}
                           for a in msg.arms}}
        with lock:
            latest["status"], latest["status_wall"] = sample, time.time()
            rec["status"].append(sample)

    def on_joint_state(msg):
        key = " ".join(msg.name)  # one sim controller per arm: its joint names, in order
        with lock:
            rec["joint_states"].setdefault(key, []).append([msg.header.stamp.to_sec()] + list(msg.position))

    def on_safety(msg):
        sample = {"t": msg.header.stamp.to_sec(), "collisions": msg.collisions, "last_collision": msg.last_collision,
                  "min_arm_arm_distance": msg.min_arm_arm_distance,
                  "min_arm_arm_distance_ever": msg.min_arm_arm_distance_ever}
        with lock:
            latest["safety"] = sample
            rec["safety"].append(sample)

    def on_event(msg):
        with lock:
            rec["events"].append({"t": msg.header.stamp.to_sec(), "goal_id": msg.goal_id, "event": msg.event,
                                  "arm": msg.arm, "reason_code": msg.reason_code, "reason": msg.reason,
                                  "start_time": msg.start_time.to_sec(), "end_time": msg.end_time.to_sec(),
                                  "planning_time": msg.planning_time})

    def on_environment(msg):
        with lock:
            latest["environment"] = [o.name for o in msg.objects]

    def get(key):
        with lock:
            return latest[key]

    def wait(ready, what, deadline):
        while not ready():
            if time.time() > deadline:
                raise RuntimeError(f"{what} within {STARTUP_S:g} s of the start")
            time.sleep(0.05)

    def pose(p):
        m = Pose()
        m.position.x, m.position.y, m.position.z = p[:3]
        m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = p[3:]
        return m

    result = {"name": job["name"]}
    with PrivateRos(log_dir=os.path.join(job["ros_home"], "log")) as ros:
        ros.launch("two_arms.launch", *job["launch_args"])
        rospy.init_node("throughput_worker", anonymous=True, disable_signals=True)
        rospy.Subscriber(f"{COMMANDER}/status", DualCommanderStatus, on_status, queue_size=100)
        rospy.Subscriber(f"{NS}/joint_states", JointState, on_joint_state, queue_size=2000)
        rospy.Subscriber(f"{NS}/safety", SafetyStatus, on_safety, queue_size=50)
        rospy.Subscriber(f"{NS}/environment", Environment, on_environment, queue_size=2)
        goals = rospy.Publisher(f"{COMMANDER}/goal_pose", GoalPose,
                                queue_size=sum(len(w) for w in job["waves"]) + 10)
        deadline = time.time() + STARTUP_S
        wait(lambda: (get("status") is not None and get("status")["arms"]
                      and all(a["status"] == "idle" for a in get("status")["arms"].values())
                      and get("safety") is not None and goals.get_num_connections() > 0),
             "the cell did not come up", deadline)
        published = {name for name, _type in rospy.get_published_topics()}
        result["events_topic"] = GoalEvent is not None and f"{COMMANDER}/events" in published
        if result["events_topic"]:
            rospy.Subscriber(f"{COMMANDER}/events", GoalEvent, on_event, queue_size=100000)
        if job["canopy"]:
            rospy.wait_for_service(f"{NS}/edit_environment", timeout=max(deadline - time.time(), 1.0))
            edit = rospy.ServiceProxy(f"{NS}/edit_environment", EditEnvironment)
            for o in job["canopy"]:
                reply = edit(EditEnvironmentRequest(operation=EditEnvironmentRequest.ADD, object=EnvironmentObject(
                    name=o["name"], type=o["type"], dimensions=o["dimensions"], pose=pose(o["pose"]))))
                if not reply.success:
                    raise RuntimeError(f"edit_environment refused canopy object {o['name']!r}: {reply.error}")
            names = {o["name"] for o in job["canopy"]}
            wait(lambda: get("environment") is not None and names <= set(get("environment")),
                 "the environment topic did not show the canopy", deadline)
        # The mirrors (commander, safety monitor) apply an environment in their own callbacks, a moment after it is
        # published; the subscribers' connections settle both ways.
        time.sleep(1.0)
        start = dict(get("status")["counters"])
        result["base_id"] = start["received"]  # goal ids: base + 1, ... in order of reception
        sent, waves, wave_sent = 0, list(job["waves"]), []
        result["t_first_sent"] = rospy.get_time()
        failure, last_print = "", 0.0
        while True:
            s = get("status")
            done = sum(s["counters"][k] - start[k] for k in OUTCOMES)
            if done >= sent:
                if not waves:
                    result["t_last_outcome"] = s["t"]
                    break
                wave = waves.pop(0)
                wave_sent.append(rospy.get_time())
                for g in wave:
                    msg = GoalPose(pose=PoseStamped(pose=pose(g["pose"])), assign_to=g["assign_to"],
                                   priority=g["priority"])
                    msg.pose.header.frame_id = "world"
                    msg.pose.header.stamp = rospy.Time.now()
                    goals.publish(msg)
                sent += len(wave)
            now = time.time()
            if now - get("status_wall") > STATUS_SILENCE_S:
                failure = f"the commander published no status for {STATUS_SILENCE_S:g} s"
            elif rospy.get_time() - result["t_first_sent"] > job["timeout"]:
                failure = f"not every goal had an outcome after {job['timeout']:g} s"
            if failure:
                result["t_last_outcome"] = s["t"]
                break
            if now - last_print > 2.0:
                print(f"\r  {job['name']}: {done}/{sent} goals done, "
                      f"{rospy.get_time() - result['t_first_sent']:.0f} s", end="", file=sys.stderr, flush=True)
                last_print = now
            time.sleep(0.02)
        print(f"\r  {job['name']}: {done}/{sent} goals done" + (f" — {failure}" if failure else "") + " " * 20,
              file=sys.stderr, flush=True)
        # The safety monitor's verdict on the whole run: a message published after the last outcome.
        t_end = rospy.get_time()
        while get("safety")["t"] < t_end + 0.2 and rospy.get_time() < t_end + 5.0:
            time.sleep(0.05)
        time.sleep(0.3)  # the last events and joint states in flight
        rospy.signal_shutdown("throughput_worker: run done")
        with lock:  # copies: a callback still in flight may append
            result.update({k: (dict((n, list(v)) for n, v in r.items()) if isinstance(r, dict) else list(r))
                           for k, r in rec.items()}, start_counters=start, sent=sent, wave_sent=wave_sent,
                          failure=failure)
    result["log"] = []
    for path in sorted(glob.glob(os.path.join(job["ros_home"], "multi_arm_planner", "*.log"))):
        with open(path) as f:
            result["log"] += f.read().splitlines()
    return result


def main():
    parser = argparse.ArgumentParser(description="worker process of bench/throughput_benchmark (not for direct use)")
    parser.add_argument("--job", required=True, help="the run's job (JSON)")
    parser.add_argument("--out", required=True, help="where the recorded run goes (JSON)")
    args = parser.parse_args()
    with open(args.job) as f:
        job = json.load(f)
    try:
        result = run(job)
    except KeyboardInterrupt:  # the cell is stopped already (PrivateRos' exit); the parent reports it
        sys.exit(130)
    with open(args.out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main()

"""The two ROS nodes of test_multi_host.py, each run in one network namespace (a host):

* `client` (the planning host, beside the commander): sends goals through the cell's one client and measures the
  goal-to-start latency over the link; then sends a motion for both arms and, once both have started, says so
  (file `moving`) and waits for the test to drop and restore the link (file `restored`); then sends every arm home
  and waits until each is reached (the cell resumed), and for the outcomes of the goals the link dropped under.
* `observer` (the arms' host, beside the controllers and the safety monitor): from the moment the link is down
  (file `dropped`), waits until every arm has stood still for STILL_S, and reports when, and the safety monitor's
  collision count.

Each writes its findings as JSON to the file given; the test judges them.
"""
import json
import os
import sys
import time

import numpy as np

STILL_S = 1.0  # s every arm must stand still to count as stopped
STILL_RAD = 1e-6  # rad/s: a joint slower than this is at rest


def wait_file(path, timeout):
    deadline = time.monotonic() + timeout
    while not os.path.exists(path):
        if time.monotonic() > deadline:
            raise TimeoutError(f"{path} did not appear within {timeout} s")
        time.sleep(0.02)


def client(sync_dir, out):
    import rospy

    from multi_arm_planner import Cell
    from multi_arm_planner.cell_client import CellClient
    from multi_arm_planner.test_suite import HOME, SYNC_LEFT, SYNC_RIGHT

    rospy.init_node("multi_host_client", disable_signals=True)
    cell = Cell.load()
    cell_client = CellClient.for_cell(cell)
    missing = cell_client.wait_ready(90.0)
    if missing:
        raise RuntimeError(f"the cell is not up from the planning host: {missing}")
    result = {"latency": []}
    targets = {"left_arm": SYNC_LEFT, "right_arm": SYNC_RIGHT}
    for round_ in range(3):  # out and home, three times: six goals per arm
        for q in (None, HOME):
            sent = {}
            for arm, target in targets.items():
                t = rospy.get_time()
                sent[cell_client.send(cell.fk(arm, target if q is None else q), arm)] = t
            for goal_id, t in sent.items():
                out_event = cell_client.wait_outcome(goal_id, 30.0)
                started = cell_client.events(goal_id, ("started",))
                committed = cell_client.committed(goal_id)
                result["latency"].append({
                    "goal": goal_id, "outcome": out_event.event if out_event else None,
                    "submit_to_started_s": started[0].header.stamp.to_sec() - t if started else None,
                    "planned_start_to_started_s": (started[0].header.stamp.to_sec()
                                                   - committed[-1].start_time.to_sec()) if started and committed
                    else None})
    # The motion the link drops under.
    ids = [cell_client.send(cell.fk(arm, target), arm) for arm, target in targets.items()]
    for goal_id in ids:
        cell_client.wait_event(goal_id, ("started",), 30.0)
    open(os.path.join(sync_dir, "moving"), "w").close()
    wait_file(os.path.join(sync_dir, "restored"), 120.0)
    result["during_drop"] = [getattr(cell_client.outcome(g), "event", None) for g in ids]
    home = [cell_client.send(cell.fk(arm, HOME), arm) for arm in targets]
    result["after_restore"] = []
    for goal_id in home:
        out_event = cell_client.wait_outcome(goal_id, 60.0)
        result["after_restore"].append(out_event.event if out_event else None)
    # The goals whose motions the link dropped under: failed while nothing was heard, then tried again.
    result["dropped_goals"] = [getattr(cell_client.wait_outcome(g, 30.0), "event", None) for g in ids]
    with open(out, "w") as f:
        json.dump(result, f)


def observer(sync_dir, out):
    import rospy
    from sensor_msgs.msg import JointState

    from multi_arm_planner.msg import SafetyStatus

    rospy.init_node("multi_host_observer", disable_signals=True)
    last_moving = {}  # joint name -> ROS time it was last seen moving
    seen = {}
    safety = []

    def on_joints(msg):
        now = msg.header.stamp.to_sec()
        for name, v in zip(msg.name, msg.velocity):
            seen[name] = now
            if abs(v) > STILL_RAD:
                last_moving[name] = now

    def on_safety(msg):
        safety.append(msg)

    rospy.Subscriber("/two_arms/joint_states", JointState, on_joints, queue_size=1000)
    rospy.Subscriber("/two_arms/safety", SafetyStatus, on_safety, queue_size=10)
    wait_file(os.path.join(sync_dir, "dropped"), 300.0)
    dropped = rospy.get_time()
    moving_at_drop = [n for n, t in last_moving.items() if t > dropped - 0.1]
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        now = rospy.get_time()
        if len(seen) == 12 and all(now - last_moving.get(n, -np.inf) > STILL_S for n in seen):
            break
        time.sleep(0.05)
    stopped = max(last_moving.values(), default=dropped)
    result = {"moving_at_drop": moving_at_drop, "all_still": len(seen) == 12 and all(
        rospy.get_time() - last_moving.get(n, -np.inf) > STILL_S for n in seen),
              "stopped_after_drop_s": stopped - dropped,
              "collisions": safety[-1].collisions if safety else None}
    with open(out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    {"client": client, "observer": observer}[sys.argv[1]](sys.argv[2], sys.argv[3])

"""Stopping a private cell (multi_arm_planner.ros_launch.PrivateRos) leaves no node running: roslaunch starts each
node in a session of its own, so a node that outlives roslaunch is not in roslaunch's process group."""
import os
import subprocess
import sys
import time

from multi_arm_planner.ros_launch import PrivateRos, descendants

# A stand-in for roslaunch: it starts a "node" in a session of its own that ignores SIGINT and SIGTERM (a node
# slow to stop), prints its pid, and exits on SIGINT itself.
LAUNCHER = """
import subprocess, sys, time
node = subprocess.Popen([sys.executable, "-c", "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                         "signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(120)"], start_new_session=True)
print(node.pid, flush=True)
time.sleep(120)
"""


def alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_a_node_that_outlives_its_launcher_is_stopped_too():
    ros = PrivateRos()  # not entered: no master needed for this
    launcher = subprocess.Popen([sys.executable, "-c", LAUNCHER], stdout=subprocess.PIPE, text=True,
                                start_new_session=True)
    node = int(launcher.stdout.readline())
    assert node in descendants(launcher.pid) and alive(node)
    assert os.getpgid(node) != os.getpgid(launcher.pid)  # out of the launcher's group, as roslaunch's nodes are
    ros._procs.append(launcher)
    ros.__exit__(None, None, None)
    assert launcher.poll() is not None
    deadline = time.time() + 5.0
    while alive(node) and time.time() < deadline:
        time.sleep(0.05)
    assert not alive(node)

"""The simulated controller node ends promptly on SIGINT and SIGTERM while it publishes to a subscriber.

rospy's own signal handler shut the node down from inside the main thread's publish, which held the connection's
lock the shutdown then waited for: controllers were found hung, orphaned, after test runs (py-spy: MainThread in
QueuedConnection._closed_connection_callback under Publisher.publish). The node now only notes a signal and shuts
down between control cycles. Oracle: the process exits (status 0) within a few seconds of the signal, every time.
"""
import os
import signal
import socket
import subprocess
import time

import pytest

TRIES = 3  # per signal


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def ros_env(tmp_path):
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_HOME=str(tmp_path))
    master = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    subscriber = None
    try:
        deadline = time.monotonic() + 10.0
        while subprocess.run(["rostopic", "list"], env=env, capture_output=True).returncode != 0:
            assert time.monotonic() < deadline, "the master did not come up"
            time.sleep(0.2)
        subscriber = subprocess.Popen(["rostopic", "hz", "/joint_states"], env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL)
        yield env
    finally:
        for p in (subscriber, master):
            if p is not None:
                p.terminate()
                p.wait(10.0)


def publishing(env):
    """Waits until /joint_states has a publisher (the node is up and cycling)."""
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        info = subprocess.run(["rostopic", "info", "/joint_states"], env=env, capture_output=True, text=True)
        if "/probe" in info.stdout:
            return True
        time.sleep(0.2)
    return False


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM])
def test_the_controller_node_ends_on_a_signal_while_it_publishes(ros_env, number):
    for k in range(TRIES):
        node = subprocess.Popen(["rosrun", "multi_arm_planner", "sim_controller", "__name:=probe", "_arm:=left_arm"],
                                env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            assert publishing(ros_env), "the controller never published"
            time.sleep(0.3 + 0.07 * k)  # mid-cycle at different phases
            node.send_signal(number)
            assert node.wait(5.0) == 0
        finally:
            if node.poll() is None:
                node.kill()
                node.wait()

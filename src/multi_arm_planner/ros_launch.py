"""Starting a private ROS master and a launch file from a script (benchmarks, demo): loopback only,
a free port, and everything stopped again on exit."""

import os
import signal
import socket
import subprocess
import time


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class PrivateRos:
    """`with PrivateRos() as ros: ros.launch("state_validity.launch")` — a roscore of our own on 127.0.0.1."""

    def __init__(self, log_dir=None):
        self.port = free_port()
        self.env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{self.port}", ROS_IP="127.0.0.1",
                        ROS_HOSTNAME="127.0.0.1", PATH="/usr/bin:/bin:" + os.environ.get("PATH", ""))
        if log_dir:
            self.env["ROS_LOG_DIR"] = log_dir
        self._procs = []

    def __enter__(self):
        os.environ.update({k: self.env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOSTNAME")})
        self._start(["roscore", "-p", str(self.port)])
        deadline = time.time() + 30
        while time.time() < deadline:
            if subprocess.run(["rosparam", "get", "/rosdistro"], env=self.env, capture_output=True).returncode == 0:
                return self
            time.sleep(0.3)
        self.__exit__(None, None, None)
        raise RuntimeError("roscore did not come up within 30 s")

    def launch(self, launch_file, *args):
        self._start(["roslaunch", "multi_arm_planner", launch_file, *args])

    def _start(self, cmd):
        self._procs.append(subprocess.Popen(cmd, env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                            start_new_session=True))

    def __exit__(self, *exc):
        for p in reversed(self._procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
        self._procs.clear()
        return False

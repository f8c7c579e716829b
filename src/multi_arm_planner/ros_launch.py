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
                # roslaunch starts each node in a session of its own: killing its group does not reach them.
                nodes = {pid: _started(pid) for pid in descendants(p.pid)}
                os.killpg(p.pid, signal.SIGINT)
                try:
                    # Longer than roslaunch's own escalation (SIGINT, 15 s later SIGTERM, 2 s later SIGKILL): killed
                    # sooner, it leaves a node that is slow to stop running without a master (seen: simulated
                    # controllers still alive hours after their demo run).
                    p.wait(timeout=ROSLAUNCH_STOP + 3.0)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait()  # reaped: gone once this returns
                for pid, started in nodes.items():  # whatever outlived roslaunch (the same process, not a new one)
                    if started is not None and _started(pid) == started:
                        try:
                            os.kill(pid, signal.SIGKILL)
                        except ProcessLookupError:
                            pass
        self._procs.clear()
        return False


ROSLAUNCH_STOP = 17.0  # s roslaunch takes at most to stop its nodes (its SIGINT and SIGTERM timeouts)


def _stat(pid):
    """The fields of /proc/<pid>/stat after the command name (state first), or None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def _started(pid):
    """When the process started (clock ticks since boot), or None when it is gone."""
    fields = _stat(pid)
    return None if fields is None else int(fields[19])


def descendants(pid):
    """The pids of every process below `pid` (Linux: from /proc), children first."""
    children = {}
    for entry in os.listdir("/proc"):
        fields = _stat(entry) if entry.isdigit() else None
        if fields is not None:
            children.setdefault(int(fields[1]), []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(0), []):
            out.append(child)
            todo.append(child)
    return out

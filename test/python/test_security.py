"""Security defaults (README, Security): the workspace binds ROS to loopback unless the user chose an address, and
a master started that way listens on 127.0.0.1 only."""
import os
import signal
import subprocess
import time

from multi_arm_planner.ros_launch import free_port

SETUP = os.path.join(os.path.dirname(__file__), "..", "..", ".ws", "devel", "setup.bash")


def _shell(script, **env):
    base = {k: v for k, v in os.environ.items() if k not in ("ROS_IP", "ROS_HOSTNAME")}
    base.update(env)
    return subprocess.run(["bash", "-c", f"source {SETUP} && {script}"], env=base, capture_output=True, text=True,
                          timeout=60)


def test_setup_defaults_to_loopback_and_respects_the_users_choice():
    assert _shell('echo "$ROS_IP"').stdout.strip() == "127.0.0.1"
    chosen = _shell('echo "$ROS_IP|$ROS_HOSTNAME"', ROS_HOSTNAME="robot-cell.local").stdout.strip()
    assert chosen == "|robot-cell.local"
    assert _shell('echo "$ROS_IP"', ROS_IP="10.0.0.5").stdout.strip() == "10.0.0.5"


def test_a_master_started_from_the_workspace_listens_on_loopback_only():
    env = dict(line.split("=", 1) for line in _shell("env -0").stdout.split("\0") if "=" in line)
    port = free_port()
    master = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        listening = []
        deadline = time.time() + 30
        while not listening and time.time() < deadline:
            out = subprocess.run(["ss", "-ltnH", f"sport = :{port}"], capture_output=True, text=True).stdout
            listening = [line.split()[3] for line in out.splitlines() if line.strip()]
            time.sleep(0.1)
    finally:
        os.killpg(master.pid, signal.SIGINT)
        try:
            master.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(master.pid, signal.SIGKILL)
    assert listening, "the master never listened"
    assert all(addr.startswith("127.0.0.1:") for addr in listening), listening

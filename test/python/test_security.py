"""Security defaults (README, Security): the workspace binds ROS to loopback unless the user chose an address, and
a master started that way listens on 127.0.0.1 only (read from the kernel's socket tables, no tool needed)."""
import os
import pathlib
import signal
import socket
import subprocess
import sys
import time

from multi_arm_planner.ros_launch import free_port

SETUP = pathlib.Path(__file__).resolve().parents[2] / ".ws" / "devel" / "setup.bash"
TCP_LISTEN = "0A"  # include/net/tcp_states.h: TCP_LISTEN = 10


def decode_proc_net_address(hex_address, family):
    """("127.0.0.1", 11311) from /proc/net/tcp's "0100007F:2C2F" (tcp6: 32 hex digits). The kernel prints each
    32-bit word of the address in the machine's byte order, the port as a plain number."""
    address, port = hex_address.split(":")
    words = [int(address[i:i + 8], 16) for i in range(0, len(address), 8)]
    raw = b"".join(word.to_bytes(4, sys.byteorder) for word in words)
    return socket.inet_ntop(family, raw), int(port, 16)


def listening_sockets(tables=(("/proc/net/tcp", socket.AF_INET), ("/proc/net/tcp6", socket.AF_INET6))):
    """[(address, port)] of every TCP socket in the LISTEN state, IPv4 and IPv6."""
    found = []
    for path, family in tables:
        if not os.path.exists(path):  # a kernel without IPv6
            continue
        with open(path) as f:
            next(f)  # header
            for line in f:
                fields = line.split()
                if fields[3] == TCP_LISTEN:
                    found.append(decode_proc_net_address(fields[1], family))
    return found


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
            listening = [address for address, at in listening_sockets() if at == port]
            time.sleep(0.1)
    finally:
        os.killpg(master.pid, signal.SIGINT)
        try:
            master.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(master.pid, signal.SIGKILL)
    assert listening, "the master never listened"
    assert set(listening) == {"127.0.0.1"}, listening


def test_proc_net_addresses_decode_to_what_the_kernel_was_asked_to_bind():
    """The decoder against sockets this test opens itself: loopback v4 and v6 on ports the kernel picks."""
    opened = []
    try:
        for family, address in ((socket.AF_INET, "127.0.0.1"), (socket.AF_INET6, "::1")):
            sock = socket.socket(family, socket.SOCK_STREAM)
            try:
                sock.bind((address, 0))
            except OSError:  # no IPv6 loopback in this container
                sock.close()
                continue
            sock.listen()
            opened.append(sock)
        assert opened
        found = set(listening_sockets())
        for sock in opened:
            address, port = sock.getsockname()[:2]
            assert (address, port) in found
    finally:
        for sock in opened:
            sock.close()

"""The cell on two hosts through one ROS master (issue 14), shown on this machine with two network namespaces joined by
a veth pair, both made (and removed) by the test, with addresses it picks:

* the arms' host: the master, the simulated controllers and the safety monitor (`cell.launch planning:=false`);
* the planning host: the servers, the commander (`cell.launch sim:=false monitor:=false`) and a client.

Checked: goals sent on the planning host are reached by arms on the other one, and the goal-to-start latency across
the link is measured (printed); when the link drops under two moving arms, every arm ends stopped (an observer on
the arms' host sees each joint still) with zero collisions seen by the safety monitor; when the link returns, the
cell resumes (both arms reach home, and the goals the link dropped under are tried again and reached).

Needs root (network namespaces: util-linux's unshare and nsenter; the veth pair: iproute2's `ip`, which `make deps`
installs).
"""
import json
import os
import random
import statistics
import subprocess
import sys
import time

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
NODES = os.path.join(HERE, "multi_host_nodes.py")
PORT = 11311  # each namespace has its own network stack: the default port is free in it


def ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


class TwoHosts:
    """Two network namespaces joined by a veth pair, on a /30 of 10.213.0.0/16 no interface here has. Each namespace
    is held by a process of its own (`unshare --net`), and entered with `nsenter --net`: no mounts (`ip netns`
    needs some, which a chroot may refuse), and nothing left behind: the namespaces, and with them the pair, end
    with their holders."""

    def __init__(self):
        tag = f"{os.getpid() % 100000}"
        self.links = {"arms": f"mva{tag}", "planning": f"mvp{tag}"}
        used = ip("-o", "addr").stdout
        subnet = next(k for k in random.Random(os.getpid()).sample(range(1, 250), 249) if f"10.213.{k}." not in used)
        self.address = {"arms": f"10.213.{subnet}.1", "planning": f"10.213.{subnet}.2"}
        self.holders = {}

    def __enter__(self):
        try:
            for host in self.links:
                self.holders[host] = subprocess.Popen(["unshare", "--net", "sleep", "infinity"])
            ip("link", "add", self.links["arms"], "type", "veth", "peer", "name", self.links["planning"])
            for host, holder in self.holders.items():
                ip("link", "set", self.links[host], "netns", str(holder.pid))
                self.exec(host, "ip", "addr", "add", f"{self.address[host]}/30", "dev", self.links[host])
                self.exec(host, "ip", "link", "set", self.links[host], "up")
                self.exec(host, "ip", "link", "set", "lo", "up")
        except BaseException:
            self.__exit__()
            raise
        return self

    def command(self, host, *cmd):
        return ["nsenter", f"--net=/proc/{self.holders[host].pid}/ns/net", *cmd]

    def exec(self, host, *cmd):
        done = subprocess.run(self.command(host, *cmd), capture_output=True, text=True)
        assert done.returncode == 0, f"{' '.join(cmd)} on the {host} host: {done.stderr.strip()}"
        return done

    def link(self, up):
        self.exec("planning", "ip", "link", "set", self.links["planning"], "up" if up else "down")

    def __exit__(self, *exc):
        for holder in self.holders.values():
            holder.kill()
            holder.wait()


def ros_env(hosts, host, tmp):
    return dict(os.environ, ROS_MASTER_URI=f"http://{hosts.address['arms']}:{PORT}", ROS_IP=hosts.address[host],
                ROS_HOSTNAME=hosts.address[host], ROS_HOME=os.path.join(tmp, host), ROS_LOG_DIR=os.path.join(tmp, host),
                PATH="/usr/bin:/bin:/usr/sbin:/sbin:" + os.environ.get("PATH", ""))


def can_make_namespaces():
    return os.geteuid() == 0 and subprocess.run(["unshare", "--net", "true"], capture_output=True).returncode == 0


def test_the_cell_on_two_hosts_survives_the_link_dropping(tmp_path):
    assert can_make_namespaces(), "network namespaces need root (unshare --net), and veth pairs iproute2 (make deps)"
    tmp = str(tmp_path)
    procs = []
    with TwoHosts() as hosts:
        def start(host, *cmd, log):
            f = open(os.path.join(tmp, log), "w")
            procs.append(subprocess.Popen(hosts.command(host, *cmd),
                                          env=ros_env(hosts, host, tmp), stdout=f, stderr=subprocess.STDOUT,
                                          start_new_session=True))
            return procs[-1]

        try:
            start("arms", "roscore", "-p", str(PORT), log="roscore.log")
            time.sleep(2.0)
            start("arms", "roslaunch", "multi_arm_planner", "cell.launch", "planning:=false", log="arms.log")
            start("planning", "roslaunch", "multi_arm_planner", "cell.launch", "sim:=false", "monitor:=false",
                  log="planning.log")
            sync = os.path.join(tmp, "sync")
            os.makedirs(sync)
            client = start("planning", sys.executable, NODES, "client", sync, os.path.join(tmp, "client.json"),
                           log="client.log")
            observer = start("arms", sys.executable, NODES, "observer", sync, os.path.join(tmp, "observer.json"),
                             log="observer.log")
            deadline = time.monotonic() + 240
            while not os.path.exists(os.path.join(sync, "moving")):
                assert client.poll() is None, open(os.path.join(tmp, "client.log")).read()[-3000:]
                assert time.monotonic() < deadline, "the client never got both arms moving"
                time.sleep(0.02)
            hosts.link(False)
            open(os.path.join(sync, "dropped"), "w").close()
            assert observer.wait(timeout=90) == 0, open(os.path.join(tmp, "observer.log")).read()[-3000:]
            time.sleep(2.0)  # the link stays down a while after the arms have stopped
            hosts.link(True)
            open(os.path.join(sync, "restored"), "w").close()
            assert client.wait(timeout=120) == 0, open(os.path.join(tmp, "client.log")).read()[-3000:]
        finally:
            for p in reversed(procs):
                if p.poll() is None:
                    os.killpg(p.pid, 2)
            for p in reversed(procs):
                try:
                    p.wait(timeout=25)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, 9)
                    p.wait()
    with open(os.path.join(tmp, "client.json")) as f:
        seen = json.load(f)
    with open(os.path.join(tmp, "observer.json")) as f:
        watched = json.load(f)
    latencies = [g["submit_to_started_s"] for g in seen["latency"]]
    late = [g["planned_start_to_started_s"] for g in seen["latency"]]
    print(f"goal to start across the link: median {statistics.median(latencies) * 1e3:.0f} ms, max "
          f"{max(latencies) * 1e3:.0f} ms; started after the planned start by median "
          f"{statistics.median(late) * 1e3:.0f} ms, max {max(late) * 1e3:.0f} ms")
    assert all(g["outcome"] == "reached" for g in seen["latency"]), seen["latency"]
    assert watched["moving_at_drop"], "the link dropped while no arm moved"
    assert watched["all_still"], watched
    assert watched["collisions"] == 0, watched
    assert seen["after_restore"] == ["reached", "reached"], seen
    # Nothing accepted is lost: the goals whose motions the link dropped under (failed: "controller lost") were
    # tried again once it returned.
    assert seen["dropped_goals"] == ["reached", "reached"], seen


if __name__ == "__main__":
    raise SystemExit(pytest.main([__file__, "-v", "-s"]))

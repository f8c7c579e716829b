"""The harvest demo's run in the simulated default cell (the rospy side; rospy is imported when a run starts).

Everything the run learns comes through the cell's one client, `CellClient`: the canopy goes in through
edit_environment, each fruit through submit_goal (its id is the answer), and what becomes of it from its
GoalEvents; the commander's status, the safety monitor's status and the joint states as the client keeps them."""

import glob
import os
import shutil
import tempfile
import time

from .demo_recorder import Recorder


class CellError(RuntimeError):
    """The cell did not come up or stopped answering."""


class CellRun:
    """One run of a scenario in the cell that a PrivateRos has launched."""

    STARTUP_TIMEOUT = 90.0  # s for the cell to come up and take the canopy
    STATUS_SILENCE = 5.0    # s without a commander status that count as the cell having stopped
    PROGRESS_PERIOD = 5.0   # s between progress lines

    def __init__(self, scenario, cell, out):
        import rospy

        from .cell_client import CellClient

        self.scenario, self.cell, self.out = scenario, cell, out
        rospy.init_node("harvest_demo", anonymous=True, disable_signals=True)
        self.client = CellClient.for_cell(cell)
        self._started = time.monotonic()

    def _left(self):
        return max(self.STARTUP_TIMEOUT - (time.monotonic() - self._started), 1.0)

    def wait_until_ready(self):
        """Until every arm is idle and the commander takes goals."""
        missing = self.client.wait_ready(timeout=self._left())
        if missing:
            raise CellError(f"the cell did not come up within {self.STARTUP_TIMEOUT:g} s of the start: {missing}")

    def add_canopy(self):
        """Adds the scenario's objects through edit_environment; returns once the environment topic (which the
        commander and the safety monitor mirror) holds them all."""
        import rospy

        client = self.client
        for o in self.scenario.canopy:
            try:
                reply = client.edit_environment("add", o.name, o.type, o.dimensions, o.pose, timeout=self._left())
            except (rospy.ROSException, rospy.ServiceException) as e:
                raise CellError(f"edit_environment: {e}") from None
            if not reply.success:
                raise CellError(f"edit_environment refused canopy object {o.name!r}: {reply.error}")
        names = {o.name for o in self.scenario.canopy}

        def mirrored():
            env = client.environment()
            return env is not None and names <= {o.name for o in env.objects}
        if not client.wait_until(mirrored, self._left()):
            raise CellError(f"the environment topic did not show the canopy within {self.STARTUP_TIMEOUT:g} s")
        # The mirrors apply the version in their own nodes' callbacks, a moment after it is published.
        time.sleep(0.5)
        self.out(f"demo: canopy of {len(names)} objects added (environment version {client.environment().version})")

    def harvest(self):
        """Sends the fruit wave by wave and records until each has an outcome, the timeout passes or the commander
        falls silent; returns the record."""
        client, scenario = self.client, self.scenario
        t0 = client.now()
        recorder = Recorder(self.cell.arms, t0, reworks_before=client.status().reworks)
        seen = len(client.events())  # what happened before the first goal is not the run's
        waves = [[f for f in scenario.fruit if f.wave == w] for w in sorted({f.wave for f in scenario.fruit})]
        sent, failure, last_progress = [], "", time.monotonic()

        def feed():
            nonlocal seen
            events = client.events()
            for e in events[seen:]:
                recorder.on_event(e)
            seen = len(events)
            recorder.on_status(client.status())
            safety = client.safety()[0]
            if safety is not None:
                recorder.on_safety(safety)
            for line in recorder.take_lines():
                self.out(line)

        while True:
            feed()
            if recorder.finished(sent):
                if not waves:
                    break
                wave, ids, t = waves.pop(0), [], client.now()
                for f in wave:
                    ids.append(client.send(f.pose, f.assign_to, f.priority))
                    recorder.add_goal(ids[-1], f)
                sent += ids
                consecutive = ids == list(range(ids[0], ids[0] + len(ids)))  # unless another client sent goals
                self.out(f"[{t - t0:6.1f} s] wave {wave[0].wave}: {len(wave)} fruit sent ("
                         + (f"goal {ids[0]}" if len(ids) == 1 else f"goals {ids[0]}..{ids[-1]}" if consecutive
                            else "goals " + ", ".join(map(str, ids))) + ")")
                continue
            if client.now() - client.status().header.stamp.to_sec() > self.STATUS_SILENCE:
                failure = "the commander stopped publishing its status"
                break
            if client.now() - t0 > scenario.timeout:
                failure = f"not every goal had an outcome after the timeout of {scenario.timeout:g} s"
                break
            if time.monotonic() - last_progress >= self.PROGRESS_PERIOD:
                self.out(recorder.progress_line(client.now()))
                last_progress = time.monotonic()
            time.sleep(0.05)
        end = client.now()
        # The safety monitor's verdict on the whole run: a message that left after the last outcome.
        client.wait_safety_after(time.monotonic(), timeout=5.0)
        feed()
        history = {arm: client.joint_history(arm, t0, end) for arm in self.cell.arms}
        return recorder.record(scenario, end, history, failure)


def run_scenario(scenario, cell, output_dir, out=print, config=None):
    """Starts the cell (two_arms.launch with `config`, default the default cell, simulated arms; its own master,
    its own ROS_HOME), adds the canopy, harvests, stops the cell (also on errors and Ctrl-C); returns the record.
    The logs of the commander and of the safety monitor (its collision events in detail) are kept in output_dir for
    the reader; the run itself learns nothing from them."""
    import rospy

    from .ros_launch import PrivateRos

    ros_home = tempfile.mkdtemp(prefix="demo_ros_")
    os.environ["ROS_HOME"] = ros_home  # the nodes' logs, the commander's module log among them
    try:
        with PrivateRos(log_dir=os.path.join(ros_home, "log")) as ros:
            out(f"demo: starting the cell (private ROS master on port {ros.port}) ...")
            ros.launch("two_arms.launch", f"planner:={scenario.planner}", "sim:=true",
                       *([f"config:={config}"] if config else []))
            run = CellRun(scenario, cell, out)
            run.wait_until_ready()
            if scenario.canopy:
                run.add_canopy()
            record = run.harvest()
            rospy.signal_shutdown("harvest demo done")
        out("demo: cell stopped")
        return record
    finally:
        for pattern, name in (("multi_arm_planner/*.log", "commander.log"), ("log/*/*safety_monitor*.log",
                                                                             "safety_monitor.log")):
            for path in glob.glob(os.path.join(ros_home, pattern)):
                shutil.copyfile(path, os.path.join(output_dir, name))
        shutil.rmtree(ros_home, ignore_errors=True)

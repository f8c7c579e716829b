#!/usr/bin/python3
"""rostest of the cell in rviz: `roslaunch multi_arm_planner two_arms.launch rviz:=true` under Xvfb renders the robot,
the environment and the cell's markers.

The test starts its own Xvfb (a display number Xvfb picks itself, a 1280x960 screen written to an XWD file by
-fbdir) and runs two_arms.launch rviz:=true with DISPLAY set and Mesa's software renderer, as a user would, against
rostest's master; it drives the cell through CellClient. It adds a box through edit_environment and waits for
/two_arms/cell_markers to draw it (beside the ground and the base box) at its pose and size; sends one goal per arm
(the two outer-side poses of two_arms.test, which never interfere), waits for both to be reached and for
cell_markers to hold both tool paths and both goals in the "reached" colour, then reads the framebuffer until rviz
has drawn them: in its 3D view (the columns mostly, the rows partly of the configured background colour: the
ground covers the bottom of the view) many distinct colours, not uniform, the robot's material colour (from
robot_description) on thousands of pixels, the environment's colour, each arm's tool path colour (or the rework
colour where the plan was reworked) and the reached colour present. The frame is saved as rviz_frame.png in the
test results folder. Last, the box is removed through edit_environment and its marker must disappear.
"""
import ctypes
import os
import select
import shutil
import signal
import struct
import subprocess
import tempfile
import threading
import time
import unittest
import xml.etree.ElementTree as ET

import numpy as np
import rosgraph
import rospkg
import rospy
import rostest
import yaml
from PIL import Image
from visualization_msgs.msg import MarkerArray

from multi_arm_planner import Cell, goal_events as ev
from multi_arm_planner.cell_client import CellClient
from multi_arm_planner.cell_markers import ARM_COLOURS, ENVIRONMENT_COLOUR, OUTCOME_COLOURS, REWORKED_COLOUR
from multi_arm_planner.goal_input import matrix_from_pose

NS = "/two_arms/"
SCREEN = (1280, 960)
CELL = Cell.load()
GOALS = {"left_arm": np.array([2.3, -1.2, 1.0, -0.8, 1.2, 0.0]),   # outer sides: no interference
         "right_arm": np.array([0.8, -1.2, 1.0, -0.8, 1.2, 0.0])}
# In front of the arms, between them, on the ground: in view and in neither outer-side motion's way.
BOX_SIZE = [0.2, 0.2, 0.2]
BOX_POSE = np.eye(4)
BOX_POSE[:3, 3] = [0.0, 0.6, 0.1]
RVIZ_CONFIG = os.path.join(rospkg.RosPack().get_path("multi_arm_planner"), "config", "rviz", "two_arms.rviz")
COLOUR_TOLERANCE = 40  # per channel, 0..255: unlit line strips come out within it of their colour
MIN_ROBOT_PIXELS = 5000
MIN_MARKER_PIXELS = 50


# --- the frame ----------------------------------------------------------------------------------------------
def read_xwd(path):
    """(height, width, 3) uint8 RGB of an XWD file as Xvfb -fbdir writes it (TrueColor, 32 bits per pixel)."""
    with open(path, "rb") as f:
        data = f.read()
    header = struct.unpack(">25I", data[:100])
    header_size, width, height, byte_order = header[0], header[4], header[5], header[7]
    bits_per_pixel, bytes_per_line, ncolors = header[11], header[12], header[19]
    red_mask, green_mask, blue_mask = header[14:17]
    if bits_per_pixel != 32 or (red_mask, green_mask, blue_mask) != (0xFF0000, 0xFF00, 0xFF):
        raise ValueError(f"unexpected XWD pixel format: {bits_per_pixel} bits, masks {header[14:17]}")
    pixels = np.frombuffer(data, dtype="<u4" if byte_order == 0 else ">u4", count=height * bytes_per_line // 4,
                           offset=header_size + 12 * ncolors).reshape(height, bytes_per_line // 4)[:, :width]
    return np.stack([(pixels >> 16) & 0xFF, (pixels >> 8) & 0xFF, pixels & 0xFF], axis=-1).astype(np.uint8)


def view_area(rgb, background):
    """The part of the frame that is rviz's 3D view: the columns at least 30 % background (the sky above the cell),
    the rows at least 2 % background within them (the ground, drawn, covers most of the view's lower rows)."""
    is_background = np.all(rgb == background, axis=-1)
    cols = np.nonzero(is_background.mean(axis=0) >= 0.3)[0]
    if not cols.size:
        return None
    rows = np.nonzero(is_background[:, cols[0]:cols[-1] + 1].mean(axis=1) >= 0.02)[0]
    if not rows.size:
        return None
    return rgb[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]


def count_near(view, colour, tolerance=COLOUR_TOLERANCE):
    """Pixels within `tolerance` (every channel) of `colour` (0..1 floats)."""
    target = np.array(colour, dtype=float) * 255
    return int((np.abs(view.astype(float) - target).max(axis=-1) <= tolerance).sum())


def count_shaded(view, colour, min_value=50, tolerance=0.03):
    """Pixels of a lit surface of `colour` (0..1 floats): the same channel ratios, at any brightness above min."""
    v = view.astype(float)
    k = int(np.argmax(colour))
    ref = np.maximum(v[..., k], 1.0)
    match = v[..., k] >= min_value
    for c in range(3):
        match &= np.abs(v[..., c] / ref - colour[c] / colour[k]) <= tolerance
    return int(match.sum())


def frame_problems(rgb, background, robot_colour, marker_colours):
    """What is wrong with the frame (empty when rviz drew the robot and the markers)."""
    view = view_area(rgb, background)
    if view is None or view.shape[0] < 200 or view.shape[1] < 200:
        return [f"no 3D view of the background colour {background} (got {None if view is None else view.shape})"]
    problems = []
    distinct = len(np.unique(view.reshape(-1, 3), axis=0))
    if distinct < 100:
        problems.append(f"only {distinct} distinct colours in the 3D view")
    if float(view.std()) < 10:
        problems.append(f"the 3D view is nearly uniform (std {view.std():.1f})")
    robot = count_shaded(view, robot_colour)
    if robot < MIN_ROBOT_PIXELS:
        problems.append(f"{robot} pixels of the robot's colour {robot_colour} (< {MIN_ROBOT_PIXELS})")
    for name, colour in marker_colours.items():
        lit = name.startswith(("goal", "environment"))  # solids are shaded; line strips are not
        n = count_shaded(view, colour) if lit else count_near(view, colour)
        if n < MIN_MARKER_PIXELS:
            problems.append(f"{n} pixels of the {name} colour {colour} (< {MIN_MARKER_PIXELS})")
    return problems


def robot_colour(urdf):
    """The rgba colour (without alpha) of the URDF material most visuals use."""
    root = ET.fromstring(urdf)
    colours = {m.get("name"): m.find("color") for m in root.findall("material")}
    used = [m.get("name") for m in root.iter("material") if m.find("color") is None]
    name = max(set(used), key=used.count)
    return tuple(float(v) for v in colours[name].get("rgba").split()[:3])


def rviz_background():
    with open(RVIZ_CONFIG) as f:
        config = yaml.safe_load(f)
    text = config["Visualization Manager"]["Global Options"]["Background Color"]
    return tuple(int(v) for v in text.split(";"))


# --- processes ----------------------------------------------------------------------------------------------
_LIBC = ctypes.CDLL("libc.so.6")
PR_SET_PDEATHSIG = 1


def _die_with_parent():
    """In the child: SIGTERM when the test process dies (rostest's time limit kills it without tearDown)."""
    _LIBC.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def start_xvfb(fbdir, log):
    """(Popen, ":N") of an Xvfb on a display number it picks itself; its output goes to the file `log`."""
    read_end, write_end = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(write_end), "-screen", "0", f"{SCREEN[0]}x{SCREEN[1]}x24",
                             "-fbdir", fbdir, "-nolisten", "tcp"], pass_fds=(write_end,),
                            stdout=log, stderr=subprocess.STDOUT, preexec_fn=_die_with_parent)
    os.close(write_end)
    # Xvfb writes the number and the newline separately and dies if the pipe is closed in between: read both.
    data = b""
    deadline = time.time() + 20.0
    try:
        while not data.endswith(b"\n") and time.time() < deadline:
            ready, _, _ = select.select([read_end], [], [], max(0.0, deadline - time.time()))
            chunk = os.read(read_end, 64) if ready else b""
            if not chunk:
                break
            data += chunk
    finally:
        os.close(read_end)
    number = data.decode().strip()
    if not number.isdigit():
        proc.kill()
        raise RuntimeError("Xvfb did not report a display within 20 s")
    return proc, ":" + number


def stop(proc, sig, timeout):
    """Signals the process group `proc` leads, waits, kills what is left."""
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, sig)
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


def wait_for(predicate, timeout, what):
    deadline = time.time() + timeout
    while time.time() < deadline and not rospy.is_shutdown():
        if predicate():
            return
        time.sleep(0.2)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


class TestRviz(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        # The processes first: preexec_fn is only safe before rospy starts its threads.
        cls.tmp = tempfile.mkdtemp(prefix="test_rviz_")
        cls.xvfb = cls.cell = None
        with open(os.path.join(cls.tmp, "xvfb.log"), "wb") as log:
            cls.xvfb, cls.display = start_xvfb(cls.tmp, log)
        env = dict(os.environ, DISPLAY=cls.display, LIBGL_ALWAYS_SOFTWARE="1",
                   PATH="/usr/bin:/bin:" + os.environ.get("PATH", ""))
        with open(os.path.join(cls.tmp, "roslaunch.log"), "wb") as log:
            cls.cell = subprocess.Popen(["roslaunch", "multi_arm_planner", "two_arms.launch", "rviz:=true"], env=env,
                                        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                        preexec_fn=_die_with_parent)
        rospy.init_node("test_rviz")
        cls.client = CellClient.for_cell(CELL)
        cls.lock = threading.Lock()
        cls.markers = None
        cls.subs = [rospy.Subscriber(NS + "cell_markers", MarkerArray, cls._on_markers)]

    @classmethod
    def tearDownClass(cls):
        stop(cls.cell, signal.SIGINT, 30)
        if cls.xvfb is not None and cls.xvfb.poll() is None:
            cls.xvfb.terminate()
            cls.xvfb.wait(timeout=10)
        shutil.rmtree(cls.tmp, ignore_errors=True)

    @classmethod
    def _on_markers(cls, msg):
        with cls.lock:
            cls.markers = msg

    def _logs(self):
        """The end of roslaunch's and Xvfb's output, for a failure message."""
        out = []
        for name in ("roslaunch.log", "xvfb.log"):
            with open(os.path.join(self.tmp, name), errors="replace") as f:
                out.append(f"--- {name} (Xvfb on {self.display}, running: {self.xvfb.poll() is None}) ---\n"
                           + "".join(f.readlines()[-40:]))
        return "\n".join(out)

    def _latest_markers(self, ns):
        with self.lock:
            array = self.markers
        return [] if array is None else [m for m in array.markers if m.ns == ns]

    def _box_drawn(self):
        """The environment markers include a cube of the box's size at its pose (with the ground and the base
        box: one marker per box of the environment)."""
        drawn = self._latest_markers("environment")
        return len(drawn) == 3 and any(
            m.type == m.CUBE and np.allclose([m.scale.x, m.scale.y, m.scale.z], BOX_SIZE)
            and np.allclose(matrix_from_pose(m.pose), BOX_POSE, atol=1e-9) for m in drawn)

    def _markers_show(self, goal_ids):
        """cell_markers holds both tool paths and these goals' arrows in the reached colour."""
        paths = {m.id for m in self._latest_markers("tool_paths")}
        reached = {m.id for m in self._latest_markers("goals")
                   if np.allclose((m.color.r, m.color.g, m.color.b), OUTCOME_COLOURS["reached"], atol=1e-3)}
        return paths == {0, 1} and set(goal_ids) <= reached

    def _wait(self, predicate, timeout, what):
        try:
            wait_for(predicate, timeout, what)
        except AssertionError as e:
            self.fail(f"{e}\n{self._logs()}")

    def test_rviz_renders_robot_environment_and_markers(self):
        client = self.client
        missing = client.wait_ready(timeout=90)
        self.assertEqual(missing, "", self._logs())
        master = rosgraph.Master("/test_rviz")
        self._wait(lambda: any(t == NS + "cell_markers" and NS + "rviz" in nodes
                               for t, nodes in master.getSystemState()[1]), 60, "rviz subscribing cell_markers")
        self._wait(lambda: len(self._latest_markers("environment")) == 2, 20,
                   "cell_markers drawing the ground and the base box")
        reply = client.edit_environment("add", "test_box", "box", BOX_SIZE, BOX_POSE)
        self.assertTrue(reply.success, reply.error)
        self._wait(self._box_drawn, 20, "cell_markers drawing the box added through edit_environment")
        time.sleep(0.5)  # the commander's mirror applies the version in its own callback
        ids = {arm: client.send(CELL.fk(arm, q), assign_to=arm) for arm, q in GOALS.items()}
        outcomes = client.wait_outcomes(ids.values(), timeout=60)
        self.assertEqual({g: e.event for g, e in outcomes.items()}, {g: ev.REACHED for g in ids.values()},
                         self._logs())
        self._wait(lambda: self._markers_show(ids.values()), 20, "cell_markers showing both paths and goals")

        expected = {"goal reached": OUTCOME_COLOURS["reached"], "environment": ENVIRONMENT_COLOUR}
        for k, arm in enumerate(CELL.arms):
            plan = client.committed(ids[arm])[-1]
            expected[f"{arm} path"] = REWORKED_COLOUR if plan.reworked_start else ARM_COLOURS[k]
        background = rviz_background()
        colour = robot_colour(rospy.get_param(NS + "robot_description"))
        fbfile = os.path.join(self.tmp, "Xvfb_screen0")
        time.sleep(1.0)  # rviz draws the latest markers on one of its next frames (15-30 fps here)
        deadline = time.time() + 30  # software rendering on a loaded machine can be much slower
        while True:
            frame = read_xwd(fbfile)
            problems = frame_problems(frame, background, colour, expected)
            if not problems or time.time() > deadline:
                break
            time.sleep(0.5)
        png = os.path.join(rospkg.get_test_results_dir(), "multi_arm_planner", "rviz_frame.png")
        os.makedirs(os.path.dirname(png), exist_ok=True)
        Image.fromarray(frame).save(png)
        self.assertEqual(frame.shape, (SCREEN[1], SCREEN[0], 3))
        self.assertEqual(problems, [], f"frame saved as {png}")
        rospy.loginfo("test_rviz: frame saved as %s", png)

        reply = client.edit_environment("remove", "test_box")
        self.assertTrue(reply.success, reply.error)
        self._wait(lambda: len(self._latest_markers("environment")) == 2 and not self._box_drawn(), 20,
                   "the box's marker gone after its removal")


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "rviz_render", TestRviz)

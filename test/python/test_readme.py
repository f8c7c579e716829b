"""README.md, tried as a new user would: its commands are run, its tables are checked against the code.

Fenced blocks by info string:

* ```bash: run by this test, command by command (a command may span lines: a trailing backslash or an open quote
  continues it), from the repository root in a fresh `bash -c` preceded by the setup lines (`export`, `source`) of
  the README's first bash block, against a private ROS master (`multi_arm_planner.ros_launch.PrivateRos`: loopback,
  a free port). `roslaunch ...` and the node commands `rosrun multi_arm_planner sim_controller|cell_markers|...` run
  forever, so they are started in the background (a new `roslaunch` first stops the cell started before); the next
  command waits until the status shows every arm of that launch's configuration idle. Every command must exit 0;
  effects are asserted where the README promises one: the goal sent on `dual_commander/goal_pose` is reached (the
  status' `reached` counter rises); `clear_queue` clears the waiting goals (the test queues some first);
  services answer with an empty `error` (and `success` true where the answer has one), `check_state_validity` and
  `check_states` with the validity the README states; `generate_urdf` writes every arm of the configuration;
  `test_suite --list` lists every test. At the end, with the cell of the last launch and `cell_markers` up, every
  name in the ROS interface tables is checked against the master (topic and service types, actions by their goal
  topic) and every topic and service the running nodes have under /two_arms must be in those tables.
* ```yaml whose first line is `# /path/file.yaml`: written to that path before the bash blocks run (the bash blocks
  use it) and loaded with `Cell.load` on its own.
* ```python: run with /usr/bin/python3; the objects it builds are then checked (the Rework succeeded, ...). A block
  whose first line starts with `# with the cell running` is run against the running cell after the bash blocks,
  in their environment, and must print the outcome its comments promise (`reached`).
* ```console: commands this test must not run (they build, run for minutes, or need a display or real arms). Each
  must match an entry of ELSEWHERE, which names who runs it instead, and that entry's evidence must be present:
  - `make demo`: the acceptance entry point, run by `make demo` itself; `test_demo.py` runs the same `scripts/demo`
    on `config/scenarios/test_small.yaml` in `make test`;
  - `make test`: CI (`.ci/run`);
  - `make build`: the first step of `make test` (and of `make demo`);
  - `make bench`: not run by CI (the benchmarks take long); `test_cell_run.py` covers the parts they share;
  - `roslaunch multi_arm_planner two_arms.launch rviz:=true`, and the same under Xvfb with LIBGL_ALWAYS_SOFTWARE=1:
    `test/ros/rviz.test` (test_rviz.py starts its own Xvfb and that launch with Mesa's software renderer; it does not
    call xvfb-run itself);
  - `rosrun multi_arm_planner test_suite` (the menu) and `... --run all --seed ... --report ...`:
    `test/ros/test_suite.test` (test_test_suite.py runs both).
  ```text blocks are output or definitions, not run.

The tables: every launch file has an argument table whose arguments and defaults are exactly the file's; every
parameter table lists exactly the parameters its node's code reads (scripts/<node>, src/multi_arm_planner/<node>.py,
src/nodes/<node>.cpp), with the code's defaults and types; the message tables list exactly the fields of their .msg
files; the map of the tree names files that exist.

Runs in about a minute (two cell start-ups); no timing is asserted.
"""
import ast
import collections
import os
import pathlib
import re
import shlex
import signal
import subprocess
import time
import xml.etree.ElementTree as ET

import pytest
import yaml

from multi_arm_planner import Cell, cell_config, urdf_generator

ROOT = pathlib.Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
PYTHON = "/usr/bin/python3"
STATUS = "/dual_commander/status"  # under the cell's namespace

Block = collections.namedtuple("Block", "info text line heading")
Table = collections.namedtuple("Table", "header rows line heading section")

# Commands that run until stopped: started in the background.
LONG_RUNNING = re.compile(r"^(roslaunch\s|rosrun\s+multi_arm_planner\s+(sim_controller|cell_markers|safety_monitor|"
                          r"dual_commander)\b)")

# Console commands and who runs them instead: (pattern, who, file, text that file must hold).
ELSEWHERE = [
    (r"make demo$", "make demo itself; test_demo.py runs scripts/demo on test_small.yaml",
     "test/python/test_demo.py", '"scripts" / "demo"'),
    (r"make demo$", "make demo runs scripts/demo on the harvest", "Makefile", "scripts/demo --scenario"),
    (r"make test$", "CI", ".ci/run", "make test"),
    (r"make build$", "make test", "Makefile", "test: build"),
    (r"make bench$", "nobody automatically (long); test_cell_run.py covers the shared parts",
     "test/python/test_cell_run.py", "cell_run"),
    (r"(LIBGL_ALWAYS_SOFTWARE=1 xvfb-run .* )?roslaunch multi_arm_planner two_arms\.launch rviz:=true$",
     "test/ros/rviz.test", "test/ros/test_rviz.py", '"two_arms.launch", "rviz:=true"'),
    (r"LIBGL_ALWAYS_SOFTWARE=1 xvfb-run .*rviz:=true$", "test/ros/rviz.test (its own Xvfb, Mesa in software)",
     "test/ros/test_rviz.py", 'LIBGL_ALWAYS_SOFTWARE="1"'),
    (r"rosrun multi_arm_planner test_suite$", "test/ros/test_suite.test (the menu from stdin)",
     "test/ros/test_test_suite.py", "input=stdin"),
    (r"rosrun multi_arm_planner test_suite --run all --seed \d+ --report \S+$", "test/ros/test_suite.test",
     "test/ros/test_test_suite.py", '"--run", "all", "--seed"'),
]


# ---- reading the README -------------------------------------------------------------------------------------------
def readme_lines():
    return README.read_text().splitlines()


def blocks():
    """Every fenced code block, with the heading it is under."""
    out, heading, info, start, body = [], "", None, 0, []
    for number, line in enumerate(readme_lines(), start=1):
        if info is None:
            if line.startswith("```"):
                info, start, body = line[3:].strip(), number, []
            elif line.startswith("#"):
                heading = line.lstrip("#").strip()
        elif line.startswith("```"):
            out.append(Block(info, "\n".join(body) + "\n", start, heading))
            info = None
        else:
            body.append(line)
    assert info is None, f"README.md:{start}: unterminated code block"
    return out


def tables():
    """Every markdown table: its header cells, its rows (cells, stripped), the ### and ## headings above it."""
    out, heading, section, current = [], "", "", None
    in_code = False
    for number, line in enumerate(readme_lines(), start=1):
        if line.startswith("```"):
            in_code = not in_code
        if in_code:
            continue
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if current is None:
                current = Table(cells, [], number, heading, section)
            elif not all(re.fullmatch(r":?-+:?", c) for c in cells):
                current.rows.append(cells)
            continue
        if current is not None:
            out.append(current)
            current = None
        if line.startswith("## "):
            section = heading = line[3:].strip()
        elif line.startswith("### "):
            heading = line[4:].strip()
    if current is not None:
        out.append(current)
    return out


def ticked(text):
    return re.findall(r"`([^`]+)`", text)


def commands(text):
    """The shell commands of a block: comment lines skipped, continuation lines and open quotes joined."""
    out, acc = [], ""
    for line in text.splitlines():
        if not acc and (not line.strip() or line.lstrip().startswith("#")):
            continue
        acc = acc + "\n" + line if acc else line
        if acc.rstrip().endswith("\\"):
            continue
        try:
            shlex.split(acc, comments=True)
        except ValueError:  # an open quote: the command goes on
            continue
        out.append(acc)
        acc = ""
    assert not acc, f"unterminated command: {acc}"
    return out


def one_line(command):
    """The command's words, joined by single blanks: no continuations, comments or quotes (for matching)."""
    return " ".join(shlex.split(command.replace("\\\n", " "), comments=True))


# ---- static checks ------------------------------------------------------------------------------------------------
def test_the_readme_has_the_blocks_this_test_runs():
    infos = collections.Counter(b.info for b in blocks())
    assert infos["bash"] >= 8 and infos["console"] >= 3 and infos["python"] == 3 and infos["yaml"] >= 1
    assert set(infos) <= {"bash", "console", "python", "yaml", "text"}, infos
    setup = [one_line(c) for c in commands(blocks_of("bash")[0].text) if c.split()[0] in ("export", "source")]
    assert setup == ["export PATH=/usr/bin:$PATH", "source .ws/devel/setup.bash"]


def blocks_of(info):
    return [b for b in blocks() if b.info == info]


def test_every_console_command_is_run_elsewhere():
    for block in blocks_of("console"):
        for command in commands(block.text):
            line = one_line(command)
            covering = [e for e in ELSEWHERE if re.fullmatch(e[0], line)]
            assert covering, f"README.md:{block.line}: {line!r} is neither run by this test nor listed in ELSEWHERE"
            for _, who, path, needle in covering:
                assert needle in (ROOT / path).read_text(), f"{line!r}: {who}: {path} no longer holds {needle!r}"


def _launch_default(value):
    return value.replace("$(find multi_arm_planner)/", "") or "''"  # an empty default is shown as ''


def test_launch_argument_tables_are_the_launch_files():
    documented = {}
    for t in tables():
        if t.header[:2] == ["argument", "default"]:
            files = [w for w in ticked(t.heading) if w.endswith(".launch")]
            assert len(files) == 1, f"README.md:{t.line}: an argument table under a heading naming one launch file"
            documented[files[0]] = {ticked(r[0])[0]: r[1] for r in t.rows}
    assert set(documented) == {p.name for p in (ROOT / "launch").glob("*.launch")}
    for name, rows in documented.items():
        args = {a.get("name"): a.get("default") for a in ET.parse(ROOT / "launch" / name).getroot().findall("arg")}
        assert set(rows) == set(args), f"{name}: README lists {sorted(rows)}, the file has {sorted(args)}"
        for arg, default in args.items():
            assert rows[arg] == f"`{_launch_default(default)}`", f"{name}: {arg} defaults to {default!r}"


REQUIRED = object()    # Python get_param without a default: raises when unset
UNSPECIFIED = object()  # C++ getParam without a default: the code decides what unset means
PY_PARAM = re.compile(r'get_param\(\s*"(~?\w+)"\s*(?:,\s*([^)]*?))?\s*\)')
CPP_PARAM = re.compile(r'\b(p?nh_?)\.(param|getParam)(?:<[^>]*>)?\(\s*"(\w+)"\s*,\s*\w+\s*(?:,\s*([^)]*?))?\s*\)')


def code_parameters(node):
    """{name: default} of every parameter the node's code reads ('~x' private); REQUIRED when it has no default."""
    sources = [p for p in (ROOT / "scripts" / node, ROOT / "src" / "multi_arm_planner" / f"{node}.py",
                           ROOT / "src" / "nodes" / f"{node}.cpp") if p.exists()]
    assert sources, f"no code for a node named {node!r}"
    if any(p.suffix == ".cpp" for p in sources):
        sources.append(ROOT / "src" / "nodes" / "conversions.cpp")  # loadModelFromParams
    params = {}
    for path in sources:
        text = path.read_text()
        for name, default in PY_PARAM.findall(text):
            params[name] = REQUIRED if not default else _literal(default)
        for handle, _, name, default in CPP_PARAM.findall(text):
            params[("~" if handle.startswith("pnh") else "") + name] = UNSPECIFIED if not default else _literal(default)
    return params


def _literal(text):
    """A default as written in the code: a literal, or a module constant of the package (NAME = literal)."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        pass
    assert re.fullmatch(r"[A-Z_][A-Z0-9_]*", text), f"cannot read the default {text!r}"
    for path in sorted((ROOT / "src" / "multi_arm_planner").glob("*.py")):
        m = re.search(rf"^{text}\s*=\s*([^#\n]+)", path.read_text(), re.M)
        if m:
            return ast.literal_eval(m.group(1).strip())
    raise AssertionError(f"no constant {text} in src/multi_arm_planner")


def _readme_value(cell):
    words = ticked(cell)
    if len(words) != 1 or cell != f"`{words[0]}`":
        return cell
    word = words[0]
    if word in ("true", "false"):
        return word == "true"
    if word in ("{}", "[]"):
        return ast.literal_eval(word)
    try:
        return float(word)
    except ValueError:
        return word


TYPE_NAMES = {bool: "bool", int: "int", float: "double", str: "string", dict: "dict", list: "list"}


def test_parameter_tables_are_what_the_code_reads():
    seen = set()
    for t in tables():
        if t.header[:3] != ["parameter", "type", "default"]:
            continue
        node = ticked(t.heading)[0]
        seen.add(node)
        code = code_parameters(node)
        rows = {ticked(r[0])[0]: r for r in t.rows}
        assert set(rows) == set(code), f"{node}: README lists {sorted(rows)}, the code reads {sorted(code)}"
        for name, default in code.items():
            _, kind, cell, _ = rows[name][:4]
            if default is REQUIRED:
                assert cell == "required", f"{node} {name}: the code has no default"
            elif default is UNSPECIFIED:
                continue
            elif default in (None, ""):
                assert cell != "required", f"{node} {name}: the code has a default"
            else:
                value = _readme_value(cell)
                assert value == default and isinstance(value, bool) == isinstance(default, bool), \
                    f"{node} {name}: README says {cell}, the code's default is {default!r}"
                assert kind == TYPE_NAMES[type(default)], f"{node} {name}: type {kind}, default {default!r}"
    assert seen >= {"dual_commander", "state_validity_server", "rework_server", "sim_controller", "safety_monitor",
                    "cell_markers"}


def msg_fields(name):
    fields = {}
    for line in (ROOT / "msg" / name).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line and "=" not in line:
            kind, field = line.split()
            fields[field] = kind
    return fields


def test_message_tables_are_the_msg_files():
    checked = 0
    for t in tables():
        files = [w for w in ticked(t.heading) if w.endswith(".msg")]
        if t.header[:2] != ["field", "type"] or not files:
            continue
        documented = {}
        for row in t.rows:
            for field in ticked(row[0]):
                documented[field] = ticked(row[1])[0]
        assert documented == msg_fields(files[0]), files[0]
        checked += 1
    assert checked >= 3


def test_the_map_of_the_tree_names_what_exists():
    rows = [t for t in tables() if t.section == "Map of the tree"][0].rows
    for path_cell, what in rows:
        dirs = []
        for path in ticked(path_cell):
            assert (ROOT / path).exists(), path
            dirs.append(ROOT / path if (ROOT / path).is_dir() else (ROOT / path).parent)
        for word in ticked(what):
            if re.fullmatch(r"[\w.-]+\.(py|test|sh|md|yaml|rviz)", word):
                assert any(list(d.rglob(word)) for d in dirs), f"{word} is not under {path_cell}"
            elif re.fullmatch(r"\w+", word) and (ROOT / "scripts").samefile(dirs[0]):
                assert (ROOT / "scripts" / word).exists(), word
    for target in re.findall(r"\]\(([^)#]+)\)", README.read_text()):
        assert (ROOT / target).exists(), target


def test_links_within_the_readme_have_their_headings():
    slugs, in_code = set(), False
    for line in readme_lines():
        in_code ^= line.startswith("```")
        if line.startswith("#") and not in_code:
            title = line.lstrip("#").strip().lower()
            slugs.add(re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", title)))
    text = "\n".join(line for line in readme_lines())
    for anchor in re.findall(r"\]\(#([^)]+)\)", text):
        assert anchor in slugs, anchor


def test_the_goal_message_shown_is_the_msg_file():
    shown = [b.text for b in blocks_of("text") if b.text.startswith("geometry_msgs/PoseStamped pose")]
    definition = [line for line in (ROOT / "msg" / "GoalPose.msg").read_text().splitlines()
                  if line.strip() and not line.startswith("#")]
    assert shown == ["\n".join(definition) + "\n"]


def yaml_files():
    """{path: text} of the yaml blocks that name their file on their first line."""
    out = {}
    for block in blocks_of("yaml"):
        m = re.match(r"# (/\S+\.yaml)\b", block.text)
        if m:
            out[m.group(1)] = block.text
    return out


def test_the_configuration_example_is_a_valid_cell(tmp_path):
    files = yaml_files()
    assert "/tmp/three_arms.yaml" in files
    path = tmp_path / "three_arms.yaml"
    path.write_text(files["/tmp/three_arms.yaml"])
    cell = Cell.load(str(path))
    assert cell.arms == ["left_arm", "right_arm", "middle_arm"]
    assert cell.check(cell.home)
    assert cell.arm_joint_names("middle_arm")[0] == "middle_shoulder_pan_joint"
    assert cell.arm_joint_names("middle_arm")[-1] == "middle_wrist_3_joint"
    urdf = urdf_generator.generate(cell_config.load(str(path))[0])
    assert '<link name="middle_tool0">' in urdf and 'name="middle_base_mount_joint"' in urdf


LIVE_PYTHON = "# with the cell running"


def test_the_python_example_runs():
    block = [b for b in blocks_of("python") if not b.text.startswith(LIVE_PYTHON)][0]
    checks = """
assert cell.arms == ["left_arm", "right_arm"] and len(cell.joint_names) == 12
assert cell.check(cell.home) and not cell.check(q) and len(valid) == 1000
assert cell.check_contacts(q)["contacts"] and not cell.check_segment(cell.home, q)
assert abs(cell.clearance(cell.home)["arm_arm"] - 0.318) < 5e-4
import numpy as np
assert np.allclose(cell.ik("right_arm", pose, seed=goal)[0], goal, atol=1e-6)
assert res.success and res.reason == "" and res.trajectory.duration > 0, res.reason
print("example ok")
"""
    proc = subprocess.run([PYTHON, "-c", block.text + checks], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0 and "example ok" in proc.stdout, proc.stdout + proc.stderr


def test_the_robot_files_example_runs():
    (block,) = [b for b in blocks_of("python") if "plan_arm" in b.text]
    checks = """
assert cell.joint_names == Cell.load().joint_names and "shelf_bottom" in [o["name"] for o in cell.objects()]
assert [a["name"] for a in cell.attached_objects()] == ["fruit"]
assert plan.success and plan.trajectory.duration > 0 and cell.check_limits("left_arm", plan.trajectory) == ""
print("example ok")
"""
    proc = subprocess.run([PYTHON, "-c", block.text + checks], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0 and "example ok" in proc.stdout, proc.stdout + proc.stderr


# ---- the commands, against a running cell -------------------------------------------------------------------------
FILL_QUEUE = """
import sys, time
import rospy
from multi_arm_planner import Cell
from multi_arm_planner.goal_input import quaternion_from_matrix
from multi_arm_planner.msg import GoalPose
cell = Cell.load()
rospy.init_node("test_readme_queue", anonymous=True, disable_signals=True)
pub = rospy.Publisher("/two_arms/dual_commander/goal_pose", GoalPose, queue_size=50)
deadline = time.time() + 30
while pub.get_num_connections() < 1 and time.time() < deadline:
    time.sleep(0.05)
poses = [cell.fk("left_arm", q) for q in ([1.5, -0.9, 1.4, -1.2, 1.0, 0.0], cell.home[:6])]
for k in range(int(sys.argv[1])):
    T = poses[k % 2]
    msg = GoalPose(assign_to="left_arm", priority=0)
    msg.pose.header.frame_id = "world"
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in T[:3, 3])
    o.x, o.y, o.z, o.w = quaternion_from_matrix(T[:3, :3])
    pub.publish(msg)
time.sleep(1.0)
"""


def _yaml_doc(text):
    docs = [d for d in yaml.safe_load_all(text) if d is not None]
    return docs[0] if docs else None


def live_topics(master):
    """{topic: type} of every topic a running node publishes or subscribes to, as each node answers through its own
    API (getPublications, getSubscriptions), not as the master remembers it."""
    import socket
    import xmlrpc.client

    import rosgraph

    publishers, subscribers, _ = master.getSystemState()
    nodes = {node for _, names in publishers + subscribers for node in names}
    out, timeout = {}, socket.getdefaulttimeout()
    socket.setdefaulttimeout(5.0)
    try:
        for node in sorted(nodes):
            try:
                proxy = xmlrpc.client.ServerProxy(master.lookupNode(node))
                for answer in (proxy.getPublications("/test_readme"), proxy.getSubscriptions("/test_readme")):
                    if answer[0] == 1:
                        out.update({topic: kind for topic, kind in answer[2]})
            except (OSError, xmlrpc.client.Error, rosgraph.MasterError):
                continue  # gone meanwhile
    finally:
        socket.setdefaulttimeout(timeout)
    return out


class Shell:
    """The README's commands in the environment of a private master."""

    def __init__(self, env, setup, log_dir):
        self.env, self.setup, self.log_dir = env, setup, log_dir
        self.background = []  # (command, Popen)
        self.arms = None      # the arms of the latest launch, until the cell is seen up
        self.cell_arms = []   # the arms of the running cell
        self.ns = "/two_arms"  # the namespace of the latest launch

    def script(self, command):
        return "\n".join(self.setup + [command])

    # --- the cell ---
    def status(self, timeout=15.0):
        try:
            proc = subprocess.run(["rostopic", "echo", "-n", "1", self.ns + STATUS], env=self.env, capture_output=True,
                                  text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        return _yaml_doc(proc.stdout) if proc.returncode == 0 else None

    def wait_status(self, ok, what, timeout=60.0):
        deadline = time.time() + timeout
        status = None
        while time.time() < deadline:
            status = self.status()
            if status is not None and ok(status):
                return status
            time.sleep(0.3)
        raise AssertionError(f"{what}: not within {timeout:.0f} s; last status: {status}")

    @staticmethod
    def idle(arms):
        return lambda s: [a["arm"] for a in s["arms"]] == arms and all(a["status"] == "idle" for a in s["arms"])

    def wait_cell(self):
        if self.arms is not None:
            self.wait_status(self.idle(self.arms), f"the cell with arms {self.arms} up and idle", timeout=90.0)
            self.cell_arms, self.arms = self.arms, None

    def start(self, command):
        words = shlex.split(command, comments=True)
        if words[0] == "roslaunch":
            self.stop_background()
            config = next((w.split(":=", 1)[1] for w in words if w.startswith("config:=")), None)
            if config and not os.path.isabs(config):
                config = str(ROOT / config)  # cell.launch takes relative paths from the package's directory
            self.arms = [a["name"] for a in cell_config.load(config)[0]["arms"]]
            # cell.launch's namespace: its ns argument, else the configuration file's name; two_arms.launch's
            ns = next((w.split(":=", 1)[1] for w in words if w.startswith("ns:=")), None)
            generic = words[2] == "cell.launch"
            self.ns = "/" + (ns or (pathlib.Path(config).stem if generic and config else "two_arms"))
        log = open(self.log_dir / f"background_{len(self.background)}.log", "w")
        proc = subprocess.Popen(["bash", "-c", self.script(command)], env=self.env, cwd=ROOT, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        self.background.append((command, proc))

    def stop_background(self):
        for _, proc in reversed(self.background):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for _, proc in reversed(self.background):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        self.background.clear()

    # --- one command ---
    def run(self, command):
        if LONG_RUNNING.match(command):
            return self.start(command)
        self.wait_cell()
        for _, proc in self.background:
            assert proc.poll() is None, f"{proc.args[-1]!r} exited with {proc.returncode}"
        line = one_line(command)
        words = shlex.split(command.replace("\\\n", " "), comments=True)
        before = self.status() if "/two_arms/dual_commander/" in line and line.startswith("rostopic pub") else None
        if "dual_commander/clear_queue" in line:
            self.fill_queue(10)
        proc = subprocess.run(["bash", "-o", "pipefail", "-c", self.script(command)], env=self.env, cwd=ROOT,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, f"{line}\nexit {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        self.check_effect(line, words, proc.stdout, before)

    def run_python(self, text):
        proc = subprocess.run(["bash", "-c", self.script(f"{PYTHON} - <<'PYTHON_EOF'\n{text}\nPYTHON_EOF")],
                              env=self.env, cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, f"the live python block\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        assert proc.stdout.startswith("reached"), proc.stdout[-3000:]

    def fill_queue(self, n):
        proc = subprocess.run([PYTHON, "-c", FILL_QUEUE, str(n)], env=self.env, capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 0, proc.stderr[-3000:]
        self.wait_status(lambda s: len(s["queue"]) >= 2, "goals waiting in the queue", timeout=20.0)

    def check_effect(self, line, words, out, before):
        if line.startswith("rostopic pub") and "dual_commander/goal_pose" in line:
            self.wait_status(lambda s: s["reached"] > before["reached"], "the goal reached", timeout=60.0)
        elif line.startswith("rostopic pub") and "dual_commander/clear_queue" in line:
            self.wait_status(lambda s: s["cleared"] > before["cleared"] and not s["queue"], "the queue cleared")
            self.wait_status(lambda s: all(a["status"] == "idle" for a in s["arms"]), "the arms idle again")
        elif line.startswith("rostopic echo"):
            assert _yaml_doc(out) is not None, f"{line}: no message"
        elif line.startswith("rosservice call"):
            answer = _yaml_doc(out)
            assert isinstance(answer, dict), f"{line}: {out}"
            assert answer.get("error", "") == "", f"{line}: {answer['error']}"
            assert answer.get("success", True) is True, f"{line}: {answer}"
            service = words[2]
            if service.endswith("/check_state_validity"):  # the README: the stretched-out arm collides
                assert answer["valid"] is False and answer["contacts"] and answer["within_limits"] is True
            elif service.endswith("/check_states"):
                assert answer["valid"] == [True, False]
            elif service.endswith("/compute_ik"):
                assert answer["num_solutions"] > 0
            elif service.endswith("/edit_environment"):
                names = [o["name"] for o in answer["objects"]]
                assert ("crate" in names) == ("operation: add" in line), names
            elif service.endswith("/rework"):
                assert answer["trajectory"]["points"]
        elif "generate_urdf" in line:
            config, output = words[words.index("generate_urdf") + 1], words[words.index("-o") + 1]
            urdf = pathlib.Path(output).read_text()
            for arm in cell_config.load(config)[0]["arms"]:
                assert f'name="{arm["prefix"]}base_mount_joint"' in urdf, arm["name"]
        elif "test_suite --list" in line:
            from multi_arm_planner.test_suite import TESTS

            assert all(f"{t.name}: " in out for t in TESTS), out

    # --- the interface tables against the running graph ---
    def check_interface(self):
        import rosgraph
        import rosnode
        import rosservice

        deadline = time.time() + 30
        master = rosgraph.Master("/test_readme")
        while "/two_arms/cell_markers" not in dict(master.getTopicTypes()) and time.time() < deadline:
            time.sleep(0.3)
        # A node of an earlier launch killed before it could unregister stays in the master's lists (seen in a fresh
        # root: the three-arm cell's middle_arm action topics): nodes that no longer answer are dropped (their
        # services with them), and as stale topics may sit under a name a node of a later launch took, the topics
        # are those the running nodes themselves report.
        _, gone = rosnode.rosnode_ping_all()
        if gone:
            rosnode.cleanup_master_blacklist(master, gone)
        topics = live_topics(master)
        services = {name for name, _ in master.getSystemState()[2]}
        documented_topics, documented_services, documented_actions = set(), set(), set()
        for t in tables():
            if t.section != "ROS interface" or t.header[:3] != ["name", "kind", "type"]:
                continue
            for row in t.rows:
                names = [n for n in ticked(row[0]) if n.startswith("/")]
                kind, types = row[1], [w for w in ticked(row[2]) if re.fullmatch(r"\w+/\w+", w)]
                assert names and types, row
                for name in names:
                    for arm in (self.cell_arms if "<arm>" in name else [None]):
                        full = name.replace("<arm>", arm) if arm else name
                        if "action" in kind:
                            documented_actions.add(full)
                            live = topics.get(full + "/goal")
                            assert live in [w + "ActionGoal" for w in types], f"{full}: action goal type {live}"
                        elif "service" in kind:
                            documented_services.add(full)
                            assert full in services, f"{full}: no such service"
                            assert rosservice.get_service_type(full) in types, full
                        else:
                            documented_topics.add(full)
                            assert topics.get(full) in types, f"{full}: type {topics.get(full)}, README {types}"
        for name in topics:
            if not name.startswith("/two_arms/"):
                continue
            base, _, leaf = name.rpartition("/")
            if leaf in ("goal", "cancel", "status", "feedback", "result") and base in documented_actions:
                continue
            assert name in documented_topics, f"topic {name} ({topics[name]}) is not in the README's tables"
        for name in services:
            if name.startswith("/two_arms/") and not name.endswith(("/get_loggers", "/set_logger_level",
                                                                    "/tf2_frames")):
                assert name in documented_services, f"service {name} is not in the README's tables"


def test_the_readme_commands_work_on_a_running_cell(tmp_path):
    from multi_arm_planner.ros_launch import PrivateRos

    bash = blocks_of("bash")
    setup = [c for c in commands(bash[0].text) if c.split()[0] in ("export", "source")]
    for path, text in yaml_files().items():
        pathlib.Path(path).write_text(text)
    saved = {k: os.environ.get(k) for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOSTNAME")}
    try:
        with PrivateRos(log_dir=str(tmp_path / "ros_log")) as ros:
            shell = Shell(dict(ros.env, ROS_HOME=str(tmp_path / "ros_home")), setup, tmp_path)
            try:
                ran = 0
                for block in bash:
                    for command in commands(block.text):
                        if command not in setup:
                            shell.run(command)
                            ran += 1
                shell.wait_cell()
                for block in blocks_of("python"):
                    if block.text.startswith(LIVE_PYTHON):
                        shell.run_python(block.text)
                        ran += 1
                shell.check_interface()
                assert ran >= 15
            finally:
                shell.stop_background()
    finally:
        for key, value in saved.items():  # PrivateRos points os.environ at its master: undo that
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


if __name__ == "__main__":
    raise SystemExit(pytest.main([__file__, "-v"]))

"""The workspace layout (README, Quick start): .ws/src/multi_arm_planner is a directory of links to the repository's
entries, never a link back to the directory that holds .ws, so rosrun's `find -L` over the package meets no file
system loop and finds each script once; tools/link_source_space.sh keeps it in step with the repository and
converts the old single-link layout."""
import os
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]
SETUP = ROOT / ".ws" / "devel" / "setup.bash"
LINK = ROOT / "tools" / "link_source_space.sh"


def link_source_space(root, ws):
    return subprocess.run(["bash", str(LINK), str(root), str(ws), "pkg"], capture_output=True, text=True, timeout=30)


def test_rosrun_runs_a_script_without_file_system_loop_noise():
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_IP", "ROS_HOSTNAME")}
    proc = subprocess.run(["bash", "-c", f"source {SETUP} && rosrun multi_arm_planner generate_urdf --help"],
                          env=env, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "File system loop" not in proc.stderr, proc.stderr
    assert "non-unique" not in proc.stdout, proc.stdout  # rosrun asks which one when it finds several
    assert proc.stdout.startswith("usage: generate_urdf"), proc.stdout


def test_the_workspace_source_space_holds_no_link_back_to_the_repository():
    source_space = ROOT / ".ws" / "src" / "multi_arm_planner"
    assert source_space.is_dir() and not source_space.is_symlink()
    for entry in source_space.iterdir():
        assert entry.is_symlink(), entry
        assert pathlib.Path(os.readlink(entry)) == ROOT / entry.name
    names = {entry.name for entry in source_space.iterdir()}
    assert ".ws" not in names and ".git" not in names
    assert {"package.xml", "CMakeLists.txt", "scripts", "src", "test"} <= names


def test_the_old_single_link_is_converted_and_the_links_follow_the_repository(tmp_path):
    root = tmp_path / "repo"
    for name in ("a", ".hidden", ".git", "scripts"):
        (root / name).mkdir(parents=True)
    (root / "scripts" / "tool").write_text("#!/bin/sh\n")
    (root / "file.txt").write_text("kept\n")
    ws = root / ".ws"
    (ws / "src").mkdir(parents=True)
    (ws / "src" / "pkg").symlink_to(root)  # the old layout: a loop through .ws

    proc = link_source_space(root, ws)
    assert proc.returncode == 0, proc.stderr
    source_space = ws / "src" / "pkg"
    assert source_space.is_dir() and not source_space.is_symlink()
    assert sorted(p.name for p in source_space.iterdir()) == [".hidden", "a", "file.txt", "scripts"]
    assert (root / "file.txt").read_text() == "kept\n"  # removing the old link left the repository alone
    found = subprocess.run(["find", "-L", str(source_space), "-name", "tool"], capture_output=True, text=True)
    assert found.stderr == "" and found.stdout.split() == [str(source_space / "scripts" / "tool")]

    (root / "a").rmdir()
    (root / "b").mkdir()
    proc = link_source_space(root, ws)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in source_space.iterdir()) == [".hidden", "b", "file.txt", "scripts"]


def test_a_file_of_its_own_in_the_source_space_is_refused(tmp_path):
    root = tmp_path / "repo"
    (root / "a").mkdir(parents=True)
    source_space = root / ".ws" / "src" / "pkg"
    source_space.mkdir(parents=True)
    (source_space / "notes.txt").write_text("mine\n")
    proc = link_source_space(root, root / ".ws")
    assert proc.returncode == 1
    assert "notes.txt is not a link" in proc.stderr
    assert (source_space / "notes.txt").read_text() == "mine\n"

"""Tests of the rviz markers' logic (multi_arm_planner.cell_markers.CellMarkers), ROS-free: messages (GoalEvent,
Environment, SafetyStatus) are built by hand and fed directly, no master."""

import math

import numpy as np
import pytest
from multi_arm_planner.msg import Environment, EnvironmentObject, GoalEvent, GoalPose, SafetyStatus
from visualization_msgs.msg import Marker

from multi_arm_planner.cell_markers import (ARM_COLOURS, ARROW_LENGTH, CONTACT_COLOUR, ENVIRONMENT_COLOUR, MAX_GOALS,
                                            OUTCOME_COLOURS, REWORKED_COLOUR, CellMarkers)
from multi_arm_planner.goal_input import matrix_from_pose, quaternion_from_matrix

HOME = np.array([0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0])
OUTER = {"left_arm": np.array([2.3, -1.2, 1.0, -0.8, 1.2, 0.0]),  # the outer sides: never in each other's way
         "right_arm": np.array([0.8, -1.2, 1.0, -0.8, 1.2, 0.0])}
CROSSING_LEFT = np.array([0.0, -0.2, 0.0, 0.0, 0.0, 0.0])  # reaches over into the upright right arm


def goal_msg(T, assign_to="", frame="world"):
    g = GoalPose(assign_to=assign_to, priority=1)
    g.pose.header.frame_id = frame
    g.pose.pose.position.x, g.pose.pose.position.y, g.pose.pose.position.z = (float(v) for v in T[:3, 3])
    o = g.pose.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_matrix(T[:3, :3])
    return g


def event(kind, goal_id, goal=None, arm="", **fields):
    """A GoalEvent as the commander publishes it: every event of a goal carries the goal as received."""
    e = GoalEvent(goal_id=goal_id, event=kind, arm=arm, **fields)
    if goal is not None:
        e.goal = goal
    return e


def plan_msg(cell, arm, waypoints, start=100.0, reworked=(), goal_id=0, goal=None):
    """A `committed` event (goal_id 0: an arm's make-way move home, which carries no goal)."""
    trajectory = cell.time_parameterize(arm, np.array(waypoints), start_time=start)
    msg = event("committed", goal_id, goal, arm, trajectory=trajectory.to_msg(),
                reworked_start=[a for a, _ in reworked], reworked_end=[b for _, b in reworked])
    return msg, trajectory


def pose_of(T):
    g = goal_msg(T)
    return g.pose.pose


def env_msg(objects, version=1):
    """An Environment of (name, type, dimensions, 4x4)."""
    return Environment(version=version, objects=[EnvironmentObject(name=n, type=k, dimensions=list(d),
                                                                   pose=pose_of(T)) for n, k, d, T in objects])


def default_environment(cell):
    return [(o["name"], o["type"], o["dimensions"], o["pose"]) for o in cell.objects()]


def of(markers, ns):
    return {m.id: m for m in markers if m.ns == ns}


def points(marker):
    return np.array([[p.x, p.y, p.z] for p in marker.points])


def colour(marker):
    return (marker.color.r, marker.color.g, marker.color.b)


def scale(marker):
    return np.array([marker.scale.x, marker.scale.y, marker.scale.z])


def translated(xyz, rotation=np.eye(3)):
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = xyz
    return T


QUARTER_ABOUT_X = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # local z -> world -y


@pytest.fixture
def markers(cell):
    return CellMarkers(cell)


def test_nothing_to_draw_is_a_lone_deleteall_in_the_cell_frame(markers):
    out = markers.markers()
    assert len(out) == 1 and out[0].action == Marker.DELETEALL and out[0].header.frame_id == "world"


# --- the environment ------------------------------------------------------------------------------------------------
def test_the_cells_environment_is_drawn_as_solids_at_their_poses(cell, markers):
    objects = default_environment(cell)
    assert {n for n, *_ in objects} == {"ground", "base_box"}
    markers.on_environment(env_msg(objects))
    drawn = list(of(markers.markers(), "environment").values())
    assert len(drawn) == len(objects)
    for (name, kind, dims, T), m in zip(objects, drawn):
        assert m.type == Marker.CUBE and m.header.frame_id == "world", name
        np.testing.assert_allclose(scale(m), dims)
        np.testing.assert_allclose(matrix_from_pose(m.pose), T, atol=1e-12)
        assert colour(m) == pytest.approx(ENVIRONMENT_COLOUR) and m.color.a == 1.0


def test_round_objects_have_rviz_scales_and_a_capsule_has_its_end_spheres(markers):
    markers.on_environment(env_msg([("ball", "sphere", [0.1], translated([0.2, 0.5, 0.4])),
                                    ("post", "cylinder", [0.05, 0.6], translated([0.0, 0.7, 0.3])),
                                    ("rail", "capsule", [0.03, 0.4], translated([0.1, 0.6, 0.8], QUARTER_ABOUT_X))]))
    ball, post, rail, end_a, end_b = of(markers.markers(), "environment").values()
    assert ball.type == Marker.SPHERE and scale(ball) == pytest.approx([0.2, 0.2, 0.2])
    assert post.type == Marker.CYLINDER and scale(post) == pytest.approx([0.1, 0.1, 0.6])
    assert rail.type == Marker.CYLINDER and scale(rail) == pytest.approx([0.06, 0.06, 0.4])
    np.testing.assert_allclose(matrix_from_pose(rail.pose)[:3, :3], QUARTER_ABOUT_X, atol=1e-12)
    assert end_a.type == end_b.type == Marker.SPHERE and scale(end_a) == pytest.approx([0.06, 0.06, 0.06])
    ends = sorted([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in (end_a, end_b)])
    np.testing.assert_allclose(ends, [[0.1, 0.4, 0.8], [0.1, 0.8, 0.8]], atol=1e-12)  # +-0.2 m along world y


def test_a_mesh_is_its_triangles_and_an_attached_object_rides_on_its_link(cell, markers):
    from geometry_msgs.msg import Point

    from multi_arm_planner.msg import AttachedObject

    tetra = EnvironmentObject(name="tetra", type="mesh", pose=pose_of(translated([0.0, 0.6, 0.3])),
                              vertices=[Point(0, 0, 0), Point(0.1, 0, 0), Point(0, 0.1, 0), Point(0, 0, 0.1)],
                              triangles=[0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3])
    msg = env_msg(default_environment(cell))
    msg.objects.append(tetra)
    msg.attached = [AttachedObject(link="left_tool0", object=EnvironmentObject(
        name="fruit", type="sphere", dimensions=[0.04], pose=pose_of(translated([0.0, 0.0, 0.05]))))]
    markers.on_environment(msg)
    mesh = list(of(markers.markers(), "environment").values())[-1]
    assert mesh.type == Marker.TRIANGLE_LIST and len(mesh.points) == 12
    assert [mesh.points[3].x, mesh.points[3].y, mesh.points[3].z] == pytest.approx([0.0, 0.0, 0.0])
    fruit, = of(markers.markers(), "attached").values()
    assert fruit.header.frame_id == "left_tool0" and fruit.type == Marker.SPHERE
    assert scale(fruit) == pytest.approx([0.08, 0.08, 0.08])
    assert fruit.pose.position.z == pytest.approx(0.05)
    assert [a["name"] for a in markers.cell.attached_objects()] == ["fruit"]


def test_every_edit_replaces_the_drawn_environment(cell, markers):
    canopy = ("canopy", "box", [0.4, 0.3, 0.02], translated([0.0, 0.6, 1.0]))
    markers.on_environment(env_msg(default_environment(cell) + [canopy], version=2))
    assert len(of(markers.markers(), "environment")) == 3
    moved = ("canopy", "box", [0.4, 0.3, 0.02], translated([0.0, 0.6, 1.2]))
    markers.on_environment(env_msg(default_environment(cell) + [moved], version=3))
    heights = sorted(m.pose.position.z for m in of(markers.markers(), "environment").values())
    assert heights[-1] == pytest.approx(1.2)
    version = markers.version
    markers.on_environment(env_msg(default_environment(cell), version=4))  # removed
    assert markers.version > version
    drawn = of(markers.markers(), "environment").values()
    assert len(drawn) == 2 and max(m.pose.position.z for m in drawn) < 0.1


def test_the_markers_cell_holds_the_environment(cell, fresh_cell, markers):
    """A collision of an arm with an object added at run time: the contacts drawn are the environment's."""
    post = ("post", "box", [0.1, 0.1, 1.0], translated(cell.fk("left_arm", HOME)[:3, 3] - [0.0, 0.0, 0.3]))
    markers.on_environment(env_msg(default_environment(cell) + [post]))
    feed_state(cell, markers, cell.home.copy(), 4.0)
    markers.on_safety(SafetyStatus(collisions=1, last_collision="left_wrist_3_link / post at 4.000",
                                   last_collision_time=4.000))
    fresh_cell.add_object(*post)
    expected = [c["point"] for c in fresh_cell.check_contacts(cell.home)["contacts"]]
    assert expected  # the post is where the left tool is
    np.testing.assert_allclose(points(of(markers.markers(), "safety_contacts")[0]), expected, atol=1e-9)


@pytest.mark.parametrize("bad, message", [
    (("cone", [0.1, 0.2]), "unknown environment object type 'cone'"),
    (("box", [0.1, 0.2]), "a box takes 3 dimensions, got 2"),
    (("sphere", [-0.1]), "radius"),
])
def test_a_bad_environment_changes_nothing(cell, markers, bad, message):
    markers.on_environment(env_msg(default_environment(cell)))
    version = markers.version
    with pytest.raises(ValueError, match=message):
        markers.on_environment(env_msg(default_environment(cell) + [("odd", *bad, translated([0.0, 0.6, 0.5]))]))
    assert markers.version == version and len(of(markers.markers(), "environment")) == 2
    assert {o["name"] for o in markers.cell.objects()} == {"ground", "base_box"}


# --- goals ----------------------------------------------------------------------------------------------------------
def test_goal_is_an_arrow_along_the_tool_axis_ending_at_the_pose(cell, markers):
    T = cell.fk("left_arm", OUTER["left_arm"])
    markers.on_event(event("received", 7, goal_msg(T, "left_arm")))
    arrow = of(markers.markers(), "goals")[7]  # the commander's id
    assert arrow.type == Marker.ARROW and arrow.header.frame_id == "world"
    start, end = points(arrow)
    np.testing.assert_allclose(end, T[:3, 3], atol=1e-9)
    np.testing.assert_allclose((end - start) / ARROW_LENGTH, T[:3, 2], atol=1e-9)
    label = of(markers.markers(), "goal_labels")[7]
    assert label.type == Marker.TEXT_VIEW_FACING and label.text == "goal 7: open"
    assert colour(arrow) == pytest.approx(OUTCOME_COLOURS["open"])


def test_final_events_colour_the_goals(cell, markers):
    goals = {arm: goal_msg(cell.fk(arm, OUTER[arm]), arm) for arm in ("left_arm", "right_arm")}
    markers.on_event(event("received", 1, goals["left_arm"]))
    markers.on_event(event("received", 2, goals["right_arm"]))
    markers.on_event(event("queued", 2, goals["right_arm"]))
    markers.on_event(event("reached", 1, goals["left_arm"], "left_arm"))
    markers.on_event(event("discarded", 2, goals["right_arm"], "right_arm", reason_code="retries_exhausted"))
    out = markers.markers()
    assert colour(of(out, "goals")[1]) == pytest.approx(OUTCOME_COLOURS["reached"])
    assert colour(of(out, "goals")[2]) == pytest.approx(OUTCOME_COLOURS["discarded"])
    assert of(out, "goal_labels")[2].text == "goal 2: discarded"


def test_a_goal_whose_received_was_missed_is_drawn_from_its_next_event(cell, markers):
    T = cell.fk("right_arm", OUTER["right_arm"])
    markers.on_event(event("reached", 12, goal_msg(T, "right_arm"), "right_arm"))
    goals = of(markers.markers(), "goals")
    assert list(goals) == [12] and colour(goals[12]) == pytest.approx(OUTCOME_COLOURS["reached"])
    np.testing.assert_allclose(points(goals[12])[1], T[:3, 3], atol=1e-9)


def test_goals_without_a_place_in_the_cell_frame_are_not_drawn(cell, markers):
    nan = goal_msg(cell.fk("left_arm", HOME))
    nan.pose.pose.position.x = float("nan")
    zero_quaternion = goal_msg(cell.fk("left_arm", HOME))
    o = zero_quaternion.pose.pose.orientation
    o.x = o.y = o.z = o.w = 0.0
    other_frame = goal_msg(cell.fk("left_arm", HOME), frame="camera")
    for goal_id, g in enumerate((nan, zero_quaternion, other_frame), start=1):
        markers.on_event(event("received", goal_id, g))
        markers.on_event(event("rejected", goal_id, g, reason_code="malformed"))
    markers.on_event(event("received", 4, goal_msg(cell.fk("left_arm", HOME), frame="/world")))
    assert list(of(markers.markers(), "goals")) == [4]


def test_goals_the_commander_rejects_are_drawn_with_their_outcome(cell, markers):
    below_ground = np.eye(4)
    below_ground[:3, 3] = [0.3, 0.3, -0.2]
    long_quaternion = goal_msg(cell.fk("left_arm", OUTER["left_arm"]))
    o = long_quaternion.pose.pose.orientation
    o.x, o.y, o.z, o.w = (3.0 * v for v in (o.x, o.y, o.z, o.w))  # the same rotation, not a unit quaternion
    for goal_id, g in ((1, goal_msg(below_ground)), (2, long_quaternion)):
        markers.on_event(event("received", goal_id, g))
        markers.on_event(event("rejected", goal_id, g, reason="below the ground"))
    goals = of(markers.markers(), "goals")
    assert colour(goals[1]) == colour(goals[2]) == pytest.approx(OUTCOME_COLOURS["rejected"])
    start, end = points(goals[2])  # drawn with the quaternion normalised
    T = cell.fk("left_arm", OUTER["left_arm"])
    np.testing.assert_allclose(end, T[:3, 3], atol=1e-9)
    np.testing.assert_allclose((end - start) / ARROW_LENGTH, T[:3, 2], atol=1e-6)


def test_only_the_latest_goals_are_drawn(cell, markers):
    g = goal_msg(cell.fk("left_arm", HOME))
    for goal_id in range(1, MAX_GOALS + 6):
        markers.on_event(event("received", goal_id, g))
    markers.on_event(event("reached", 3, g, "left_arm"))  # a late event of a goal no longer drawn: not again
    assert sorted(of(markers.markers(), "goals")) == list(range(6, MAX_GOALS + 6))


def test_a_goals_committed_event_draws_the_goal_and_the_arms_path(cell, markers):
    T = cell.fk("left_arm", OUTER["left_arm"])
    msg, _ = plan_msg(cell, "left_arm", [HOME, OUTER["left_arm"]], goal_id=3, goal=goal_msg(T, "left_arm"))
    markers.on_event(msg)
    out = markers.markers()
    assert list(of(out, "goals")) == [3] and list(of(out, "tool_paths")) == [0]
    np.testing.assert_allclose(points(of(out, "tool_paths")[0])[-1], T[:3, 3], atol=1e-6)


def test_tool_path_follows_fk_of_the_trajectory(cell, markers):
    msg, trajectory = plan_msg(cell, "left_arm", [HOME, OUTER["left_arm"]])
    markers.on_event(msg)
    path = of(markers.markers(), "tool_paths")[0]  # left_arm: the cell's first arm
    assert path.type == Marker.LINE_STRIP and colour(path) == pytest.approx(ARM_COLOURS[0])
    p = points(path)
    np.testing.assert_allclose(p[0], cell.fk("left_arm", HOME)[:3, 3], atol=1e-6)
    np.testing.assert_allclose(p[-1], cell.fk("left_arm", OUTER["left_arm"])[:3, 3], atol=1e-6)
    # every point is the tool at some instant: sampled uniformly in time over the trajectory
    times = np.linspace(trajectory.start_time, trajectory.end_time, len(p))
    expected = np.array([cell.fk("left_arm", trajectory.sample(t))[:3, 3] for t in times])
    np.testing.assert_allclose(p, expected, atol=1e-9)
    assert len(p) > 10 and np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) < 0.05  # dense enough to look smooth
    assert of(markers.markers(), "reworked") == {}


def test_reworked_stretch_is_drawn_over_the_path_in_its_own_colour(cell, markers):
    msg, trajectory = plan_msg(cell, "right_arm", [HOME, OUTER["right_arm"]], reworked=[(0.2, 0.6)])
    markers.on_event(msg)
    out = markers.markers()
    path = of(out, "tool_paths")[1]
    stretch = of(out, "reworked")[0]
    assert colour(path) == pytest.approx(ARM_COLOURS[1]) and colour(stretch) == pytest.approx(REWORKED_COLOUR)
    assert stretch.scale.x > path.scale.x  # wider, so it shows over the path
    s = points(stretch)
    start = trajectory.start_time
    np.testing.assert_allclose(s[0], cell.fk("right_arm", trajectory.sample(start + 0.2))[:3, 3], atol=1e-9)
    np.testing.assert_allclose(s[-1], cell.fk("right_arm", trajectory.sample(start + 0.6))[:3, 3], atol=1e-9)


def test_reworked_stretch_is_clipped_to_the_trajectory(cell, markers):
    msg, trajectory = plan_msg(cell, "right_arm", [HOME, OUTER["right_arm"]],
                               reworked=[(-1.0, 0.3), (50.0, 60.0)])
    markers.on_event(msg)
    stretches = of(markers.markers(), "reworked")
    assert list(stretches) == [0]  # the stretch after the end is dropped
    np.testing.assert_allclose(points(stretches[0])[0], cell.fk("right_arm", HOME)[:3, 3], atol=1e-6)


def test_a_new_plan_replaces_the_arms_previous_one(cell, markers):
    first, _ = plan_msg(cell, "left_arm", [HOME, OUTER["left_arm"]], reworked=[(0.0, 0.5)])
    second, _ = plan_msg(cell, "left_arm", [OUTER["left_arm"], HOME], start=200.0)
    other, _ = plan_msg(cell, "right_arm", [HOME, OUTER["right_arm"]])
    for msg in (first, other, second):
        markers.on_event(msg)
    out = markers.markers()
    paths = of(out, "tool_paths")
    assert sorted(paths) == [0, 1] and of(out, "reworked") == {}
    np.testing.assert_allclose(points(paths[0])[0], cell.fk("left_arm", OUTER["left_arm"])[:3, 3], atol=1e-6)


def test_plan_in_any_joint_order(cell, markers):
    msg, _ = plan_msg(cell, "left_arm", [HOME, OUTER["left_arm"]])
    reversed_msg, _ = plan_msg(cell, "left_arm", [HOME, OUTER["left_arm"]])
    reversed_msg.trajectory.joint_names.reverse()
    for p in reversed_msg.trajectory.points:
        p.positions, p.velocities, p.accelerations = (list(reversed(v)) for v in
                                                       (p.positions, p.velocities, p.accelerations))
    markers.on_event(msg)
    expected = points(of(markers.markers(), "tool_paths")[0])
    markers.on_event(reversed_msg)
    np.testing.assert_allclose(points(of(markers.markers(), "tool_paths")[0]), expected, atol=1e-9)


@pytest.mark.parametrize("change, message", [
    (lambda m: setattr(m, "arm", "middle_arm"), "unknown arm"),
    (lambda m: setattr(m, "reworked_end", []), "reworked_start has 1 entries"),
    (lambda m: setattr(m.trajectory, "points", []), "has no points"),
    (lambda m: setattr(m.trajectory, "joint_names", [n.replace("left_", "right_") for n in m.trajectory.joint_names]),
     "are not the joints"),
])
def test_malformed_plans_raise(cell, markers, change, message):
    msg, _ = plan_msg(cell, "left_arm", [HOME, OUTER["left_arm"]], reworked=[(0.1, 0.2)])
    change(msg)
    version = markers.version
    with pytest.raises(ValueError, match=message):
        markers.on_event(msg)
    assert markers.version == version and of(markers.markers(), "tool_paths") == {}


def feed_state(cell, markers, q, t):
    for arm in cell.arms:
        markers.on_joint_state(cell.arm_joint_names(arm), q[cell.arm_slice(arm)], t)


def test_collision_event_draws_the_contacts_of_the_recorded_state(cell, markers):
    safe = cell.home.copy()
    crossing = cell.home.copy()
    crossing[cell.arm_slice("left_arm")] = CROSSING_LEFT
    feed_state(cell, markers, safe, 10.0)
    feed_state(cell, markers, crossing, 10.1)
    feed_state(cell, markers, safe, 10.2)
    markers.on_safety(SafetyStatus(collisions=0))
    assert of(markers.markers(), "safety_contacts") == {}
    markers.on_safety(SafetyStatus(collisions=1, last_collision="left_upper_arm_link / right_upper_arm_link at 10.190",
                                   last_collision_time=10.190))
    out = markers.markers()
    spheres = of(out, "safety_contacts")[0]
    assert spheres.type == Marker.SPHERE_LIST and colour(spheres) == pytest.approx(CONTACT_COLOUR)
    expected = [c["point"] for c in cell.check_contacts(crossing)["contacts"]]
    np.testing.assert_allclose(points(spheres), expected, atol=1e-9)
    label = of(out, "safety_label")[0]
    assert label.text == "collision #1: left_upper_arm_link / right_upper_arm_link at 10.190"


def test_collision_without_a_state_in_contact_draws_only_the_label(cell, markers):
    feed_state(cell, markers, cell.home.copy(), 10.0)
    markers.on_safety(SafetyStatus(collisions=2, last_collision="left_forearm_link / right_forearm_link at 10.000",
                                   last_collision_time=10.000))
    out = markers.markers()
    assert of(out, "safety_contacts") == {}
    assert of(out, "safety_label")[0].text.startswith("collision #2: ")


def test_restarted_monitor_clears_the_contacts(cell, markers):
    crossing = cell.home.copy()
    crossing[cell.arm_slice("left_arm")] = CROSSING_LEFT
    feed_state(cell, markers, crossing, 5.0)
    markers.on_safety(SafetyStatus(collisions=1, last_collision="a / b at 5.000", last_collision_time=5.000))
    assert of(markers.markers(), "safety_contacts")
    markers.on_safety(SafetyStatus(collisions=0))
    assert of(markers.markers(), "safety_contacts") == {} and of(markers.markers(), "safety_label") == {}


def test_states_are_recorded_only_once_every_joint_was_seen(cell, markers):
    crossing = cell.home.copy()
    crossing[cell.arm_slice("left_arm")] = CROSSING_LEFT
    markers.on_joint_state(cell.arm_joint_names("left_arm"), CROSSING_LEFT, 1.0)  # right arm unknown yet
    markers.on_safety(SafetyStatus(collisions=1, last_collision="a / b at 1.000", last_collision_time=1.000))
    assert of(markers.markers(), "safety_contacts") == {}
    with pytest.raises(ValueError, match="2 names and 1 positions"):
        markers.on_joint_state(["a", "b"], [0.0], 1.0)


def test_version_grows_only_when_the_picture_changes(cell, markers):
    g = goal_msg(cell.fk("left_arm", HOME))
    v = markers.version
    markers.on_event(event("reached", 0, arm="left_arm"))  # the end of a make-way move: nothing to draw
    assert markers.version == v
    markers.on_event(event("received", 1, g))
    assert markers.version == v + 1
    for kind in ("queued", "planned", "started", "refused", "make_way", "stopped"):
        markers.on_event(event(kind, 1, g, "left_arm"))
    markers.on_event(event("reached", 99, GoalPose()))  # a goal without a place: not drawn
    assert markers.version == v + 1
    markers.on_event(event("reached", 1, g, "left_arm"))
    assert markers.version == v + 2
    markers.on_event(event("reached", 1, g, "left_arm"))
    assert markers.version == v + 2


def test_every_marker_is_finite_and_in_the_cell_frame(cell, markers):
    markers.on_environment(env_msg(default_environment(cell) + [
        ("rail", "capsule", [0.03, 0.4], translated([0.1, 0.6, 0.8], QUARTER_ABOUT_X))]))
    markers.on_event(event("received", 1, goal_msg(cell.fk("left_arm", OUTER["left_arm"]))))
    markers.on_event(plan_msg(cell, "left_arm", [HOME, OUTER["left_arm"]], reworked=[(0.1, 0.3)])[0])
    crossing = cell.home.copy()
    crossing[cell.arm_slice("left_arm")] = CROSSING_LEFT
    feed_state(cell, markers, crossing, 3.0)
    markers.on_safety(SafetyStatus(collisions=1, last_collision="a / b at 3.000", last_collision_time=3.000))
    out = markers.markers()
    assert {m.ns for m in out[1:]} == {"environment", "goals", "goal_labels", "tool_paths", "reworked",
                                       "safety_contacts", "safety_label"}
    assert len({(m.ns, m.id) for m in out[1:]}) == len(out) - 1
    for m in out:
        assert m.header.frame_id == "world"
        values = [m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.w, m.scale.x,
                  m.color.a] + [v for p in m.points for v in (p.x, p.y, p.z)]
        assert all(math.isfinite(v) for v in values)

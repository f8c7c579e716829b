"""Tests of the C++ core's bindings through the public Python API `multi_arm_planner.Cell`.

Expected values come from /work/shared/CONTRACT.md ("The cell", "Python API"), not from the code."""

import math

import numpy as np
import pytest

from multi_arm_planner import Cell

PI = math.pi
HOME_ARM = np.array([0.0, -PI / 2, 0.0, 0.0, 0.0, 0.0])
# Contract: at home tool0 sits at this offset from its arm's base; at all-zero joints the arm lies along +x.
HOME_TOOL_OFFSET = np.array([0.09465, 0.19145, 0.906409])
ZERO_TOOL_OFFSET = np.array([0.425 + 0.39225, 0.13585 - 0.1197 + 0.093 + 0.0823, 0.089159 - 0.09465])
BASES = {"left_arm": np.array([-0.25, 0.0, 0.025]), "right_arm": np.array([0.25, 0.0, 0.025])}
CONTRACT_JOINTS = [f"{side}_{j}" for side in ("left", "right")
                   for j in ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                             "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")]
LEFT, RIGHT = slice(0, 6), slice(6, 12)


def crossing_state(cell):
    """Left arm stretched over toward the right arm (lift -0.2 rad): the two arms intersect."""
    q = cell.home.copy()
    q[LEFT] = (0.0, -0.2, 0.0, 0.0, 0.0, 0.0)
    return q


def translation(xyz):
    pose = np.eye(4)
    pose[:3, 3] = xyz
    return pose


def mixed_states(n, n_joints, seed):
    """Half uniform over the limits (mostly colliding), half near home (mostly free), a few beyond the limits."""
    rng = np.random.default_rng(seed)
    uniform = rng.uniform(-PI, PI, (n // 2, n_joints))
    near_home = np.tile(np.tile(HOME_ARM, n_joints // 6), (n - n // 2, 1)) + rng.normal(0.0, 0.4, (n - n // 2, n_joints))
    states = np.vstack([uniform, near_home])
    states[::97, 3] = 3.3  # outside [-pi, pi]: must be invalid
    return states


# --- the cell as loaded ---------------------------------------------------------------------------
def test_default_cell_has_contract_arms_joints_and_home(cell):
    assert cell.arms == ["left_arm", "right_arm"]
    assert cell.joint_names == CONTRACT_JOINTS
    assert isinstance(cell.home, np.ndarray) and cell.home.shape == (12,)
    np.testing.assert_allclose(cell.home, np.tile(HOME_ARM, 2), atol=1e-12)
    assert cell.backend == "fcl"
    assert cell.arm_slice("right_arm") == RIGHT
    assert cell.arm_joint_names("left_arm") == CONTRACT_JOINTS[:6]


def test_default_joint_limits_are_contract_limits(cell):
    """[-pi, pi] on every joint; 3.15 rad/s for pan, lift, elbow and 3.2 rad/s for the wrists."""
    for arm in cell.arms:
        limits = cell.joint_limits(arm)
        assert len(limits) == 6
        for j, (lower, upper, velocity, acceleration, jerk) in enumerate(limits):
            assert lower == pytest.approx(-PI, abs=1e-12) and upper == pytest.approx(PI, abs=1e-12)
            assert velocity == pytest.approx(3.15 if j < 3 else 3.2)
            assert acceleration == 5.0 and jerk == 50.0  # the configuration's defaults


def test_acceleration_and_jerk_limits_per_arm_and_by_default(default_config, write_config):
    """`jerk_limits` per arm override `collision.default_jerk_limit`, and moves are timed with them: the right arm,
    four times the jerk, makes a short (jerk-limited) move 4^(1/3) times as fast."""
    default_config["arms"][1]["jerk_limits"] = [200.0] * 6
    default_config["arms"][1]["acceleration_limits"] = [6.0] * 6
    default_config.setdefault("collision", {})["default_jerk_limit"] = 50.0
    cell = Cell.load(write_config(default_config))
    assert [lim[4] for lim in cell.joint_limits("left_arm")] == [50.0] * 6
    assert [lim[3:] for lim in cell.joint_limits("right_arm")] == [(6.0, 200.0)] * 6
    step = HOME_ARM + np.array([0.002, 0, 0, 0, 0, 0])
    slow, fast = (cell.time_parameterize(arm, [HOME_ARM, step]).duration for arm in ("left_arm", "right_arm"))
    assert slow / fast == pytest.approx(4 ** (1 / 3), rel=1e-9)
    for bad, match in (([100.0] * 5, "jerk_limits has 5 values for 6 joints"), ([0.0] * 6, "finite and > 0")):
        default_config["arms"][1]["jerk_limits"] = bad
        with pytest.raises(ValueError, match=match):
            Cell.load(write_config(default_config))


def test_third_arm_from_config_file(default_config, write_config):
    """Nothing assumes two arms: a third arm in the configuration gives 3 arms, 18 joints, working kinematics."""
    default_config["arms"].append({"name": "middle_arm", "model": "ur5", "prefix": "middle_",
                                   "base_xyz": [0.0, 0.6, 0.025], "base_rpy": [0.0, 0.0, 0.0],
                                   "home": HOME_ARM.tolist()})
    cell = Cell.load(write_config(default_config, "three_arms.yaml"))
    assert cell.arms == ["left_arm", "right_arm", "middle_arm"]
    assert len(cell.joint_names) == 18
    assert cell.joint_names[:12] == CONTRACT_JOINTS
    assert cell.joint_names[12:] == [n.replace("left_", "middle_") for n in CONTRACT_JOINTS[:6]]
    np.testing.assert_allclose(cell.home, np.tile(HOME_ARM, 3), atol=1e-12)
    assert cell.arm_slice("middle_arm") == slice(12, 18)
    np.testing.assert_allclose(cell.fk("middle_arm", HOME_ARM)[:3, 3], [0.0, 0.6, 0.025] + HOME_TOOL_OFFSET, atol=1e-9)
    assert cell.check(cell.home)
    states = mixed_states(200, 18, seed=3)
    np.testing.assert_array_equal(cell.check_many(states), [cell.check(q) for q in states])
    with pytest.raises(ValueError, match=r"\(N, 18\)"):
        cell.check_many(np.zeros((2, 12)))
    with pytest.raises(ValueError, match="18 joint values"):
        cell.check(np.zeros(12))
    q = np.random.default_rng(4).uniform(-PI, PI, 6)
    pose = cell.fk("middle_arm", q)
    assert any(np.allclose(s, q, atol=1e-7) for s in cell.ik("middle_arm", pose))


def test_arm_on_a_rotated_base_round_trips_through_ik(default_config, write_config):
    """Base poses come from the configuration: a tilted, yawed base must not break fk/ik."""
    default_config["arms"].append({"name": "middle_arm", "model": "ur5", "prefix": "middle_",
                                   "base_xyz": [0.0, 0.6, 0.025], "base_rpy": [0.3, 0.2, PI / 2],
                                   "home": HOME_ARM.tolist()})
    cell = Cell.load(write_config(default_config))
    rng = np.random.default_rng(6)
    for _ in range(50):
        q = rng.uniform(-PI, PI, 6)
        pose = cell.fk("middle_arm", q)
        solutions = cell.ik("middle_arm", pose)
        for s in solutions:
            np.testing.assert_allclose(cell.fk("middle_arm", s), pose, rtol=0, atol=1e-9)
        assert min(np.abs(s - q).max() for s in solutions) < 1e-7


def test_home_outside_joint_limits_is_rejected(default_config, write_config):
    """A configured home outside the limits fails at load instead of giving an invalid Cell.home."""
    default_config["arms"][0]["home"] = [0.0, -PI / 2, 0.0, 0.0, 0.0, 5.0]  # wrist_3 beyond +pi
    with pytest.raises(ValueError, match="home"):
        Cell.load(write_config(default_config))


@pytest.mark.parametrize("key, value", [("prefix", 'left"/><link name="x'), ("name", "left arm"), ("name", "")])
def test_arm_names_and_prefixes_that_would_break_names_or_the_urdf_are_rejected(default_config, write_config,
                                                                                key, value):
    default_config["arms"][0][key] = value
    with pytest.raises(ValueError, match=f"arms\\[0\\].{key}"):
        Cell.load(write_config(default_config))


# --- forward kinematics ---------------------------------------------------------------------------
@pytest.mark.parametrize("arm", ["left_arm", "right_arm"])
def test_fk_at_home_and_zero_matches_contract(cell, arm):
    pose = cell.fk(arm, HOME_ARM)
    assert isinstance(pose, np.ndarray) and pose.shape == (4, 4) and pose.dtype == np.float64
    np.testing.assert_allclose(pose[:3, 3], BASES[arm] + HOME_TOOL_OFFSET, atol=1e-9)
    np.testing.assert_allclose(pose[3], [0, 0, 0, 1], atol=0)
    rot = pose[:3, :3]
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    # All-zero joints: upper arm and forearm horizontal along the base's +x.
    np.testing.assert_allclose(cell.fk(arm, np.zeros(6))[:3, 3], BASES[arm] + ZERO_TOOL_OFFSET, atol=1e-9)


def test_fk_agrees_with_link_poses_tool0(cell):
    q = np.random.default_rng(5).uniform(-PI, PI, 6)
    poses = cell.link_poses("right_arm", q)
    np.testing.assert_allclose(poses["right_tool0"], cell.fk("right_arm", q), atol=1e-12)
    np.testing.assert_allclose(poses["right_base_link"][:3, 3], BASES["right_arm"], atol=1e-12)


# --- inverse kinematics ---------------------------------------------------------------------------
@pytest.mark.parametrize("arm", ["left_arm", "right_arm"])
def test_ik_round_trip_on_random_states(cell, arm):
    """Every solution reproduces the pose; the state the pose came from is one of them (limits are [-pi, pi])."""
    rng = np.random.default_rng(11 if arm == "left_arm" else 12)
    for _ in range(200):
        q = rng.uniform(-PI, PI, 6)
        pose = cell.fk(arm, q)
        solutions = cell.ik(arm, pose)
        assert isinstance(solutions, list) and solutions, f"no IK solution for q={q.tolist()}"
        for s in solutions:
            assert isinstance(s, np.ndarray) and s.shape == (6,)
            assert np.all(s >= -PI) and np.all(s <= PI), f"solution {s.tolist()} outside the limits"
            np.testing.assert_allclose(cell.fk(arm, s), pose, rtol=0, atol=1e-9)
        gap = min(np.abs(s - q).max() for s in solutions)
        assert gap < 1e-7, f"q={q.tolist()} not among its own IK solutions (nearest {gap})"


def test_ik_with_seed_puts_the_seed_solution_first(cell):
    rng = np.random.default_rng(21)
    for _ in range(20):
        q = rng.uniform(-PI, PI, 6)
        pose = cell.fk("left_arm", q)
        unseeded = cell.ik("left_arm", pose)
        for s in unseeded:
            seeded = cell.ik("left_arm", pose, seed=s)
            np.testing.assert_allclose(seeded[0], s, atol=1e-9)
            # Ordering only: the same solutions come back.
            assert sorted(map(tuple, np.round(seeded, 9))) == sorted(map(tuple, np.round(unseeded, 9)))
        # A seed near q (not exactly on it) picks q.
        first = cell.ik("left_arm", pose, seed=q + 0.01)[0]
        np.testing.assert_allclose(first, q, atol=1e-7)


@pytest.mark.parametrize("xyz", [(5.0, 0.0, 0.0), (-0.25, 0.0, 1.2), (1.0, 0.5, 0.5)])
def test_ik_of_unreachable_pose_is_empty(cell, xyz):
    """The UR5 reaches ~0.95 m from its shoulder: these positions are out of reach of the left arm."""
    assert cell.ik("left_arm", translation(xyz)) == []
    assert cell.ik("left_arm", translation(xyz), seed=HOME_ARM) == []


# --- state checks -----------------------------------------------------------------------------------
def test_home_is_valid_and_crossing_state_is_not(cell):
    assert cell.check(cell.home) is True
    result = cell.check_contacts(cell.home)
    assert result["valid"] is True and result["within_limits"] is True and result["contacts"] == []

    crossing = crossing_state(cell)
    assert cell.check(crossing) is False
    result = cell.check_contacts(crossing)
    assert result["valid"] is False and result["within_limits"] is True
    assert result["contacts"], "an invalid state must name its contacts"
    pairs = [(c["body_a"], c["body_b"]) for c in result["contacts"]]
    assert any(sorted((a.split("_")[0], b.split("_")[0])) == ["left", "right"] for a, b in pairs), pairs
    for c in result["contacts"]:
        assert c["depth"] > 0
        assert np.asarray(c["point"]).shape == (3,)


def test_check_contacts_respects_max_contacts(cell):
    crossing = crossing_state(cell)
    assert len(cell.check_contacts(crossing, max_contacts=32)["contacts"]) > 1
    one = cell.check_contacts(crossing, max_contacts=1)
    assert one["valid"] is False and len(one["contacts"]) == 1


def test_state_outside_joint_limits_is_invalid_not_an_error(cell):
    q = cell.home.copy()
    q[8] = PI + 0.01
    assert cell.check(q) is False
    result = cell.check_contacts(q)
    assert result["valid"] is False and result["within_limits"] is False
    q[8] = PI  # the limit itself is allowed
    assert cell.check(q) == cell.check_contacts(q)["valid"]


def test_check_many_equals_check_on_2000_states(cell):
    states = mixed_states(2000, 12, seed=31)
    result = cell.check_many(states)
    assert isinstance(result, np.ndarray) and result.dtype == np.bool_ and result.shape == (2000,)
    expected = np.array([cell.check(q) for q in states])
    np.testing.assert_array_equal(result, expected)
    assert 0 < result.sum() < len(result), "the sample must hold both valid and invalid states"
    assert not result[::97].any(), "states beyond the joint limits must be invalid"


def test_check_many_accepts_any_layout_and_empty_input(cell):
    states = mixed_states(50, 12, seed=32)
    expected = cell.check_many(states)
    np.testing.assert_array_equal(cell.check_many(np.asfortranarray(states)), expected)
    np.testing.assert_array_equal(cell.check_many(states.tolist()), expected)
    wide = np.zeros((50, 24))
    wide[:, ::2] = states
    np.testing.assert_array_equal(cell.check_many(wide[:, ::2]), expected)  # non-contiguous view
    empty = cell.check_many(np.zeros((0, 12)))
    assert empty.shape == (0,) and empty.dtype == np.bool_


def test_clearance_keys_and_values(cell):
    home = cell.clearance(cell.home)
    assert set(home) == {"arm_arm", "arm_environment", "self"}
    assert all(isinstance(v, float) for v in home.values())
    assert 0.2 < home["arm_arm"] < 0.5
    assert 0.0 < home["arm_environment"] < 0.1  # the shoulders are a few mm above the base box
    assert 0.0 < home["self"] < math.inf
    crossing = cell.clearance(crossing_state(cell))
    assert crossing["arm_arm"] <= 1e-9  # touching or penetrating


def test_clearance_is_inf_without_environment(fresh_cell):
    for name in [o["name"] for o in fresh_cell.objects()]:
        fresh_cell.remove_object(name)
    assert fresh_cell.clearance(fresh_cell.home)["arm_environment"] == math.inf


# --- bad input --------------------------------------------------------------------------------------
def _pose_scaled(cell):
    pose = cell.fk("left_arm", HOME_ARM)
    pose[:3, :3] *= 1.1
    return pose


def _pose_reflected(cell):
    pose = cell.fk("left_arm", HOME_ARM)
    pose[:3, 0] *= -1.0
    return pose


def _with(q, index, value):
    q = np.array(q, dtype=float)
    q[index] = value
    return q


BAD_CALLS = [
    ("state_too_short", lambda c: c.check(c.home[:11]), "12 joint values, got 11"),
    ("state_too_long", lambda c: c.check(np.zeros(13)), "12 joint values, got 13"),
    ("state_empty", lambda c: c.check([]), "12 joint values, got 0"),
    ("state_2d", lambda c: c.check(c.home.reshape(2, 6)), "1-D"),
    ("state_nan", lambda c: c.check(_with(c.home, 0, np.nan)), "finite"),
    ("state_nan_names_joint", lambda c: c.check(_with(c.home, 8, np.nan)), "right_elbow_joint"),
    ("state_inf", lambda c: c.check(_with(c.home, 3, np.inf)), "finite"),
    ("state_minus_inf", lambda c: c.check(_with(c.home, 11, -np.inf)), "finite"),
    ("contacts_wrong_length", lambda c: c.check_contacts(c.home[:6]), "12 joint values"),
    ("contacts_nan", lambda c: c.check_contacts(_with(c.home, 2, np.nan)), "finite"),
    ("clearance_wrong_length", lambda c: c.clearance(c.home[:6]), "12 joint values"),
    ("clearance_inf", lambda c: c.clearance(_with(c.home, 2, np.inf)), "finite"),
    ("segment_wrong_length", lambda c: c.check_segment(c.home, c.home[:6]), "12 joint values"),
    ("segment_nan", lambda c: c.check_segment(_with(c.home, 1, np.nan), c.home), "finite"),
    ("check_many_1d", lambda c: c.check_many(c.home), "(N, 12)"),
    ("check_many_wrong_columns", lambda c: c.check_many(np.zeros((5, 11))), "(N, 12)"),
    ("check_many_3d", lambda c: c.check_many(np.zeros((2, 5, 12))), "(N, 12)"),
    ("check_many_transposed", lambda c: c.check_many(np.zeros((12, 5))), "(N, 12)"),
    ("check_many_nan", lambda c: c.check_many(np.vstack([np.tile(c.home, (3, 1)), _with(c.home, 4, np.nan)])),
     "state 3"),
    ("check_many_inf", lambda c: c.check_many(np.vstack([_with(c.home, 0, np.inf), c.home])), "non-finite"),
    ("fk_unknown_arm", lambda c: c.fk("middle_arm", HOME_ARM), "unknown arm 'middle_arm'"),
    ("ik_unknown_arm", lambda c: c.ik("nope", np.eye(4)), "unknown arm 'nope'"),
    ("joint_limits_unknown_arm", lambda c: c.joint_limits("nope"), "unknown arm"),
    ("arm_slice_unknown_arm", lambda c: c.arm_slice("nope"), "unknown arm"),
    ("fk_wrong_length", lambda c: c.fk("left_arm", np.zeros(5)), "6 joints"),
    ("fk_full_cell_state", lambda c: c.fk("left_arm", c.home), "6 joints"),
    ("fk_nan", lambda c: c.fk("left_arm", _with(HOME_ARM, 0, np.nan)), "finite"),
    ("ik_pose_3x3", lambda c: c.ik("left_arm", np.eye(3)), "4x4"),
    ("ik_pose_4x3", lambda c: c.ik("left_arm", np.eye(4)[:, :3]), "4x4"),
    ("ik_pose_flat", lambda c: c.ik("left_arm", np.eye(4).ravel()), "4x4"),
    ("ik_pose_scaled", lambda c: c.ik("left_arm", _pose_scaled(c)), "rotation"),
    ("ik_pose_reflected", lambda c: c.ik("left_arm", _pose_reflected(c)), "rotation"),
    ("ik_pose_nan", lambda c: c.ik("left_arm", _with(np.eye(4), (0, 3), np.nan)), "finite"),
    ("ik_seed_wrong_length", lambda c: c.ik("left_arm", c.fk("left_arm", HOME_ARM), seed=np.zeros(5)), "6 joints"),
    ("sphere_zero_radius", lambda c: c.add_object("bad", "sphere", [0.0]), "radius must be positive"),
    ("sphere_negative_radius", lambda c: c.add_object("bad", "sphere", [-0.1]), "radius must be positive"),
    ("box_zero_side", lambda c: c.add_object("bad", "box", [0.1, 0.0, 0.1]), "box size must be"),
    ("box_negative_side", lambda c: c.add_object("bad", "box", [0.1, 0.1, -0.1]), "box size must be"),
    ("cylinder_zero_length", lambda c: c.add_object("bad", "cylinder", [0.1, 0.0]), "length must be positive"),
    ("capsule_negative_radius", lambda c: c.add_object("bad", "capsule", [-0.1, 0.2]), "radius must be positive"),
    ("sphere_nan_radius", lambda c: c.add_object("bad", "sphere", [float("nan")]), "finite"),
    ("box_wrong_dimension_count", lambda c: c.add_object("bad", "box", [0.1, 0.1]), "takes 3 dimensions"),
    ("unknown_shape", lambda c: c.add_object("bad", "blob", [0.1]), "unknown shape type 'blob'"),
    ("duplicate_object", lambda c: c.add_object("base_box", "sphere", [0.1], translation((0, 0, 2))),
     "'base_box' already exists"),
    ("object_pose_not_rotation", lambda c: c.add_object("bad", "sphere", [0.1], _pose_scaled(c)), "rotation"),
    ("object_pose_3x3", lambda c: c.add_object("bad", "sphere", [0.1], np.eye(3)), "4x4"),
    ("remove_unknown_object", lambda c: c.remove_object("nope"), "no environment object named 'nope'"),
    ("move_unknown_object", lambda c: c.move_object("nope", np.eye(4)), "no environment object named 'nope'"),
    ("move_object_bad_pose", lambda c: c.move_object("ground", _pose_reflected(c)), "rotation"),
    ("padding_negative", lambda c: setattr(c, "padding", -0.01), "padding"),
    ("padding_nan", lambda c: setattr(c, "padding", float("nan")), "padding"),
    ("motion_clearance_zero", lambda c: setattr(c, "motion_clearance", 0.0), "motion clearance"),
]


@pytest.fixture(scope="module")
def abused_cell():
    """One Cell that receives every bad call in turn: errors must never leave it damaged."""
    return Cell.load()


@pytest.mark.parametrize("call,message", [(c, m) for _, c, m in BAD_CALLS], ids=[i for i, _, _ in BAD_CALLS])
def test_bad_input_raises_value_error_and_leaves_cell_intact(abused_cell, call, message):
    cell = abused_cell
    with pytest.raises(ValueError) as error:
        call(cell)
    assert message in str(error.value)
    # The cell still answers correctly: never a crash, never a silent "valid".
    assert cell.check(cell.home) is True
    assert cell.check(crossing_state(cell)) is False
    assert [o["name"] for o in cell.objects()] == ["base_box", "ground"]
    assert cell.objects()[0]["dimensions"] == pytest.approx([0.70, 0.25, 0.025])
    assert cell.padding == 0.0 and cell.motion_clearance == pytest.approx(0.001)
    np.testing.assert_allclose(cell.fk("left_arm", HOME_ARM)[:3, 3], BASES["left_arm"] + HOME_TOOL_OFFSET, atol=1e-9)


def test_unknown_backend_raises_value_error():
    with pytest.raises(ValueError, match="unknown collision backend 'ode'"):
        Cell.load(backend="ode")


@pytest.mark.parametrize("bottom", [(0, 0, 0, 2), (1, 1, 1, 1)])
def test_pose_with_bad_bottom_row_raises(cell, bottom):
    """A pose's bottom row is checked, not silently taken as (0, 0, 0, 1)."""
    pose = cell.fk("left_arm", HOME_ARM)
    pose[3] = bottom
    with pytest.raises(ValueError, match="pose"):
        cell.ik("left_arm", pose)


def test_missing_config_file_raises_value_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        Cell.load(str(tmp_path / "missing.yaml"))


# --- environment ------------------------------------------------------------------------------------
def test_default_environment_objects(cell):
    objects = {o["name"]: o for o in cell.objects()}
    assert list(objects) == ["base_box", "ground"]
    assert objects["base_box"]["type"] == "box"
    assert objects["base_box"]["dimensions"] == pytest.approx([0.70, 0.25, 0.025])
    np.testing.assert_allclose(objects["base_box"]["pose"][:3, 3], [0, 0, 0.0125])
    assert objects["ground"]["dimensions"] == pytest.approx([2.0, 2.0, 0.02])
    np.testing.assert_allclose(objects["ground"]["pose"][:3, 3], [0, 0, -0.025])


@pytest.mark.parametrize("backend", ["fcl", "bullet"])
def test_add_move_remove_object(backend):
    cell = Cell.load(backend=backend)
    tool = cell.fk("left_arm", HOME_ARM)[:3, 3]
    cell.add_object("probe", "sphere", [0.05], translation(tool))
    assert [o["name"] for o in cell.objects()] == ["base_box", "ground", "probe"]
    assert cell.check(cell.home) is False
    contacts = cell.check_contacts(cell.home)["contacts"]
    assert any({c["body_a"], c["body_b"]} == {"left_tool0", "probe"} for c in contacts), contacts
    assert cell.check_many(cell.home[None])[0] == np.False_

    cell.move_object("probe", translation((0.0, -1.0, 1.5)))
    assert cell.check(cell.home) is True
    np.testing.assert_allclose(cell.objects()[2]["pose"][:3, 3], [0.0, -1.0, 1.5])

    cell.move_object("probe", translation(tool))
    assert cell.check(cell.home) is False
    cell.remove_object("probe")
    assert [o["name"] for o in cell.objects()] == ["base_box", "ground"]
    assert cell.check(cell.home) is True
    # The name is free again.
    cell.add_object("probe", "box", [0.1, 0.1, 0.1], translation(tool))
    assert cell.check(cell.home) is False


@pytest.mark.parametrize("backend", ["fcl", "bullet"])
def test_removing_an_object_keeps_the_later_ones(backend):
    """Objects after a removed one move to new slots: they must still be seen where they are."""
    cell = Cell.load(backend=backend)
    tool = cell.fk("right_arm", HOME_ARM)[:3, 3]
    cell.add_object("far", "sphere", [0.05], translation((0.0, 0.0, 3.0)))
    cell.add_object("at_right_tool", "capsule", [0.03, 0.1], translation(tool))
    cell.add_object("also_far", "box", [0.1, 0.1, 0.1], translation((0.0, 1.5, 1.0)))
    assert cell.check(cell.home) is False
    cell.remove_object("far")
    cell.remove_object("ground")
    assert [o["name"] for o in cell.objects()] == ["base_box", "at_right_tool", "also_far"]
    contacts = cell.check_contacts(cell.home)["contacts"]
    assert contacts and all("at_right_tool" in (c["body_a"], c["body_b"]) for c in contacts), contacts
    cell.remove_object("at_right_tool")
    assert cell.check(cell.home) is True


def test_copy_does_not_share_environment_edits(fresh_cell):
    tool = fresh_cell.fk("left_arm", HOME_ARM)[:3, 3]
    fresh_cell.add_object("probe", "sphere", [0.05], translation(tool))
    duplicate = fresh_cell.copy()
    assert duplicate.backend == fresh_cell.backend
    assert [o["name"] for o in duplicate.objects()] == ["base_box", "ground"]
    assert duplicate.check(duplicate.home) is True
    assert fresh_cell.check(fresh_cell.home) is False


# --- motion segments --------------------------------------------------------------------------------
def test_segment_home_to_home_valid_and_into_crossing_invalid(cell):
    crossing = crossing_state(cell)
    assert cell.check_segment(cell.home, cell.home) is True
    assert cell.check_segment(cell.home, crossing) is False
    assert cell.check_segment(crossing, cell.home) is False


def test_segment_to_a_state_beyond_the_limits_is_invalid(cell):
    q = cell.home.copy()
    q[0] = PI + 0.2
    assert cell.check_segment(cell.home, q) is False


def _pan_state(cell, pan):
    q = cell.home.copy()
    q[0], q[1] = pan, -PI / 4
    return q


def test_segment_through_a_thin_obstacle_is_invalid(fresh_cell):
    """Both ends and every naive sample k/4 are free, but the tool sweeps through a 4 mm rod in between."""
    cell = fresh_cell
    q1, q2 = _pan_state(cell, PI / 2 + 0.8), _pan_state(cell, PI / 2 - 0.8)
    through = cell.fk("left_arm", _pan_state(cell, PI / 2 + 0.2)[LEFT])
    rod = translation(through[:3, 3] + 0.13 * through[:3, 2])  # 0.13 m along the tool's z axis
    assert cell.check_segment(q1, q2) is True  # free before the rod is there
    cell.add_object("rod", "cylinder", [0.004, 0.06], rod)
    samples = [q1 + k / 4 * (q2 - q1) for k in range(5)]
    assert all(cell.check(q) for q in samples), "the test needs every naive sample to be free"
    assert not cell.check(_pan_state(cell, PI / 2 + 0.2)), "the rod must be in the tool's way"
    assert cell.check_segment(q1, q2) is False
    assert cell.check_segment(q2, q1) is False


@pytest.mark.parametrize("padding", [0.0, 0.005])  # home keeps 9 mm to the base box
def test_check_segment_is_never_more_permissive_than_dense_sampling(fresh_cell, padding):
    """A certified segment is free at every point: 1001 samples of each accepted segment must all be valid."""
    cell = fresh_cell
    cell.padding = padding
    rng = np.random.default_rng(51)
    free = [q for q in mixed_states(1200, 12, seed=52)[600:] if cell.check(q)]
    assert len(free) > 100
    accepted = rejected = 0
    s = np.linspace(0.0, 1.0, 1001)[:, None]
    for _ in range(100):
        a, b = (free[i] for i in rng.integers(len(free), size=2))
        densely_free = cell.check_many(a + s * (b - a)).all()
        if cell.check_segment(a, b):
            accepted += 1
            assert densely_free, f"check_segment accepted a colliding motion {a.tolist()} -> {b.tolist()}"
        else:
            rejected += 1
    assert accepted > 10 and rejected > 10, (accepted, rejected)


def test_motion_clearance_is_kept_along_a_motion(fresh_cell):
    """A motion passing a few millimetres from an obstacle is certified with a 1 mm motion clearance and rejected
    with a clearance larger than its closest approach (measured by dense sampling)."""
    cell = fresh_cell
    q1, q2 = _pan_state(cell, PI / 2 + 0.8), _pan_state(cell, PI / 2 - 0.8)
    through = cell.fk("left_arm", _pan_state(cell, PI / 2 + 0.2)[LEFT])
    s = np.linspace(0.0, 1.0, 4001)
    for offset in np.arange(0.15, 0.30, 0.002):  # along the tool axis, beyond the gripper
        cell.add_object("twig", "sphere", [0.004], translation(through[:3, 3] + offset * through[:3, 2]))
        closest = min(cell.clearance(q1 + x * (q2 - q1))["arm_environment"] for x in s)
        if 0.003 < closest < 0.02:
            break
        cell.remove_object("twig")
    else:
        pytest.fail("no obstacle position a few millimetres from the motion")
    assert cell.motion_clearance == pytest.approx(0.001)
    assert cell.check_segment(q1, q2) is True
    cell.motion_clearance = closest + 0.002
    assert cell.check_segment(q1, q2) is False


@pytest.mark.parametrize("backend", ["fcl", "bullet"])
@pytest.mark.parametrize("padding", [0.0, 0.02])
def test_check_agrees_with_clearance_and_check_contacts(backend, padding):
    """Within the limits a state is valid exactly when every checked pair is farther apart than its margin
    (the padding against the other arms and the environment, nothing within one arm)."""
    cell = Cell.load(backend=backend)
    cell.padding = padding
    states = mixed_states(1000, 12, seed=61)
    states = states[np.all(np.abs(states) <= PI, axis=1)]
    for q in states:
        c = cell.clearance(q)
        expected = min(c["arm_arm"], c["arm_environment"]) > padding and c["self"] > 0
        valid = cell.check(q)
        assert valid == expected, (q.tolist(), c)
        assert cell.check_contacts(q)["valid"] == valid


# --- padding ----------------------------------------------------------------------------------------
def test_padding_beyond_home_clearance_makes_home_invalid(fresh_cell):
    cell = fresh_cell
    clearance = cell.clearance(cell.home)
    margin = min(clearance["arm_arm"], clearance["arm_environment"])
    cell.padding = margin - 1e-4
    assert cell.padding == pytest.approx(margin - 1e-4)
    assert cell.check(cell.home) is True
    cell.padding = margin + 1e-4
    assert cell.check(cell.home) is False
    assert cell.check_many(cell.home[None])[0] == np.False_
    assert cell.check_contacts(cell.home)["valid"] is False
    cell.padding = 0.0
    assert cell.check(cell.home) is True


def test_padding_applies_between_arms(fresh_cell):
    """Without any environment only the other arm limits the padding: arm_arm is the threshold."""
    cell = fresh_cell
    for name in [o["name"] for o in cell.objects()]:
        cell.remove_object(name)
    arm_arm = cell.clearance(cell.home)["arm_arm"]
    cell.padding = arm_arm - 1e-4
    assert cell.check(cell.home) is True
    cell.padding = arm_arm + 1e-4
    assert cell.check(cell.home) is False
    contacts = cell.check_contacts(cell.home)["contacts"]
    assert any(c["body_a"].startswith("left_") != c["body_b"].startswith("left_") for c in contacts), contacts


def test_negative_padding_raises_and_keeps_the_old_value(fresh_cell):
    fresh_cell.padding = 0.005
    with pytest.raises(ValueError, match="padding"):
        fresh_cell.padding = -0.001
    assert fresh_cell.padding == pytest.approx(0.005)


# --- backends ---------------------------------------------------------------------------------------
def test_bullet_backend_agrees_with_fcl(cell):
    bullet = Cell.load(backend="bullet")
    assert bullet.backend == "bullet"
    states = mixed_states(2000, 12, seed=41)
    fcl_valid = cell.check_many(states)
    bullet_valid = bullet.check_many(states)
    for i in np.nonzero(fcl_valid != bullet_valid)[0]:
        depths = [c["depth"] for judge in (cell, bullet) for c in judge.check_contacts(states[i])["contacts"]]
        assert max(depths, default=0.0) < 1e-4, f"fcl and bullet disagree on state {i}: {states[i].tolist()}"
    assert bullet.check(bullet.home) is True
    assert bullet.check(crossing_state(bullet)) is False


# --- allowed-collision matrix -----------------------------------------------------------------------
def test_allowed_pairs_across_arms_are_out_of_reach(cell):
    """Moving links of two arms are left unchecked only where they can never meet (the core's test proves that with
    random states): near the two bases, never the arms' outer links."""
    pairs = cell.allowed_pairs()
    assert all(len(p) == 3 for p in pairs)
    assert any({a, b} == {"left_forearm_link", "left_wrist_1_link"} and why == "adjacent" for a, b, why in pairs)
    assert any({a, b} == {"right_forearm_link", "right_wrist_1_link"} and why == "adjacent" for a, b, why in pairs)

    def moving(link):  # every link but the base moves with a joint
        return not link.endswith("base_link")

    outer = ("forearm", "wrist", "tool0")
    for a, b, why in pairs:
        sides = {a.split("_")[0], b.split("_")[0]}
        if sides == {"left", "right"} and moving(a) and moving(b):
            assert why == "workspaces apart", (a, b, why)
            assert not any(o in a for o in outer) and not any(o in b for o in outer), (a, b, why)

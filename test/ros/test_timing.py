#!/usr/bin/python3
"""Controllers as they are (issue 12), on the cell of timing.test: two_arms.launch with the configuration's time
margin (0.05 s), so the execution monitor's lag tolerance is 0.05 s too.

* Within the margin: every goal starts up to WITHIN_LATENCY late at random (the simulated controllers'
  `~start_latency_jitter`), the speed scaling moves between 1 and WITHIN_SCALE every second (UR's slider), and the
  joint states carry tracking noise, arrive up to 10 ms late and are sometimes lost. The scenarios whose plans rest
  on the other arm's timing (the collision during execution, both arms at once) run with no protective stop and no
  collision.
* Beyond the margin: the left arm starts 0.3 s late, leaving where the right arm is planned to go after it.
  Protective stops happen; every arm stopped
  decelerates within its acceleration limits (second differences of its published joint states, which are exact
  here); no collision.
"""
import threading
import time

import numpy as np
import rospy
import rostest

from test_two_arms import A_L, A_R, ARMS, C_CUT, CELL, H, L_FRONT, NS, R_INTO_L_FRONT, CellTestCase, describe, now

WITHIN_LATENCY = 0.015  # s, at random per goal
WITHIN_SCALE = 0.985    # a 1.5 s motion at this scaling ends ~0.02 s late
MEASUREMENT = {"tracking_noise": 1e-4, "joint_state_drop": 0.05, "joint_state_jitter": 0.01}
STOP_WINDOW = 1.5       # s after a stop in which the arm's joint states are taken as its stop
LIMITS = {arm: np.asarray(CELL.joint_limits(arm), dtype=float)[:, 3] for arm in ARMS}


def sim_param(arm, name, value):
    rospy.set_param(f"{NS}{arm}_controller_sim/{name}", value)


def reset_controllers():
    for arm in ARMS:
        for name, value in dict({"speed_scaling": 1.0, "start_latency": 0.0, "start_latency_jitter": 0.0},
                                **dict.fromkeys(MEASUREMENT, 0.0)).items():
            sim_param(arm, name, value)
    time.sleep(0.3)  # the controllers' parameter caches see it


class SpeedSlider(threading.Thread):
    """Moves every arm's speed scaling between 1 and `low` every `period` s until stopped."""

    def __init__(self, low, period=1.0):
        super().__init__(daemon=True)
        self.low, self.period, self.done = low, period, threading.Event()

    def run(self):
        k = 0
        while not self.done.wait(self.period):
            k += 1
            for arm in ARMS:
                sim_param(arm, "speed_scaling", self.low if k % 2 else 1.0)

    def stop(self):
        self.done.set()
        self.join()


class TestTiming(CellTestCase):
    client_name = "test_timing_client"

    def setUp(self):
        reset_controllers()
        super().setUp()

    def tearDown(self):
        reset_controllers()

    def stops_since(self, t0):
        return [e for e in self.client.events(kinds=("stopped",)) if e.header.stamp.to_sec() >= t0]

    def rounds(self, n):
        """n times: home, then the collision during execution (left to L_FRONT, right to C_CUT, whose straight path
        cuts the left's) and both arms at once to their outer sides; every goal reached."""
        for _ in range(n):
            self.home()
            left = self.send_q("left_arm", L_FRONT)
            time.sleep(0.05)  # committed first: the right arm's plan rests on the left arm's timing
            right = self.send_q("right_arm", C_CUT)
            for goal in (left, right):
                self.wait_reached(goal, 40.0)
            left, right = self.send_q("left_arm", A_L), self.send_q("right_arm", A_R)
            for goal in (left, right):
                self.wait_reached(goal, 40.0)

    def test_1_controllers_late_within_the_margin_cause_no_stop(self):
        for arm in ARMS:
            sim_param(arm, "start_latency_jitter", WITHIN_LATENCY)
            for name, value in MEASUREMENT.items():
                sim_param(arm, name, value)
        time.sleep(0.3)
        t0 = now()
        slider = SpeedSlider(WITHIN_SCALE)
        slider.start()
        try:
            self.rounds(2)
        finally:
            slider.stop()
        stops = self.stops_since(t0)
        self.assertFalse(stops, f"protective stops within the margin: {[describe(e) for e in stops]}")
        late = [e for e in self.client.events(kinds=("late",)) if e.header.stamp.to_sec() >= t0]
        rospy.loginfo(f"test_1: {len(late)} late events, no stop: {[describe(e) for e in late]}")
        self.assert_no_collisions()

    def test_2_controllers_late_beyond_the_margin_are_stopped_decelerating(self):
        self.wait_reached(self.send_q("left_arm", L_FRONT), 40.0)
        self.wait_idle()
        sim_param("left_arm", "start_latency", 0.3)
        time.sleep(0.3)
        t0 = now()
        # The right arm's goal (R_INTO_L_FRONT meets the left arm at L_FRONT only) waits for the left arm to leave;
        # once the left arm's move home is committed, the right arm is planned into where the left arm was, after
        # it has left on time. It does not leave on time. (The commander plans nothing against an arm it has seen
        # late, so the right arm's plan must be committed before that: it is waiting for it.)
        right = self.send_q("right_arm", R_INTO_L_FRONT)
        self.wait_for(lambda: self.refusals(right), 10.0, "the right arm's goal refused while the left arm is there")
        left = self.send_q("left_arm", H)
        for goal in (left, right):
            self.wait_reached(goal, 60.0)
        stops = self.stops_since(t0)
        self.assertTrue(stops, "no protective stop with the left arm 0.3 s late")
        time.sleep(STOP_WINDOW)
        for e in stops:
            self.assertEqual(e.reason_code, "late_arm", describe(e))
            samples = self.monitor.between(e.arm, e.header.stamp.to_sec() - 0.05, e.header.stamp.to_sec() + STOP_WINDOW)
            t = np.array([s for s, _ in samples])
            q = np.array([p for _, p in samples])
            self.assertGreater(len(t), 50, f"joint states of {e.arm} around its stop")
            v = np.diff(q, axis=0) / np.diff(t)[:, None]
            a = np.diff(v, axis=0) / (0.5 * (t[2:] - t[:-2]))[:, None]
            ratio = float(np.max(np.abs(a) / LIMITS[e.arm]))
            rospy.loginfo(f"test_2: {describe(e)}; largest joint acceleration {ratio:.3f} of the limit")
            self.assertLessEqual(ratio, 1.02, f"{e.arm} stopped beyond its acceleration limits: {describe(e)}")
        self.assert_no_collisions()


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "timing", TestTiming)

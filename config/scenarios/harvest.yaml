# The default harvest (make demo): a tomato row in front of the two arms of the default cell.
# Format: docs/demo.md. Every pose is in `world` (metres, radians; rpy as in config/two_arms.yaml). A fruit without
# `expect` is expected `reached`: any other outcome fails the run.
#
# Each fruit's xyz/rpy is the pose of the tool link (tool0) that picks it, pointing into the row (+y). The poses
# were chosen by computation with the canopy added: Cell.naive_plan from home for each arm (which arm reaches,
# straight or around the leaves), and for waves 0-5 the Planner itself (multi_arm_planner.planner) on each
# hand-over below, as the commander plans it: with planner rrt it succeeded in 30 of 30 tries (28 reworked), within
# the commander's rework deadline (its time estimate); with birrt 24 of 30.
#
# Waves 0-5, one fruit each, alternate between the arms in the middle of the row: each fruit's goal collides
# with the other arm parked at the previous one, so the commander asks that arm to make way (go home), and the
# blocked arm, planning against that motion home, reworks the stretch of its path the parting arm still sweeps:
# five forced Reworks. Wave 6, the bulk: 17 fruit for either arm (priority 2 in the middle first, then 1, the ends
# of the row last) and two that no arm reaches, rejected at once.
name: harvest
description: >
  Two UR5 arms harvest a tomato row between stems, leaves and a trellis wire added to the environment: first
  five hand-overs in the middle of the row, each making the commander rework a plan around the other arm's motion,
  then 17 fruit for either arm and two out of every arm's reach.
planner: rrt
timeout: 300

canopy:
  - {name: grow_bag, type: box, size: [1.5, 0.22, 0.12], xyz: [0.0, 0.72, 0.06]}
  - {name: trellis_wire, type: cylinder, radius: 0.004, length: 1.5, xyz: [0.0, 0.70, 0.98], rpy: [0.0, 1.5708, 0.0]}
  - {name: stem_1, type: cylinder, radius: 0.012, length: 0.86, xyz: [-0.48, 0.70, 0.55]}
  - {name: stem_2, type: cylinder, radius: 0.012, length: 0.86, xyz: [-0.16, 0.70, 0.55]}
  - {name: stem_3, type: cylinder, radius: 0.012, length: 0.86, xyz: [0.16, 0.70, 0.55]}
  - {name: stem_4, type: cylinder, radius: 0.012, length: 0.86, xyz: [0.48, 0.70, 0.55]}
  # leaves: thin boxes drooping towards the arms (roll -0.35); the middle of the row, where both arms work, is
  # picked clear below the top
  - {name: leaf_1, type: box, size: [0.16, 0.14, 0.006], xyz: [-0.62, 0.63, 0.45], rpy: [-0.35, 0.0, 0.3]}
  - {name: leaf_2, type: box, size: [0.16, 0.14, 0.006], xyz: [-0.40, 0.63, 0.66], rpy: [-0.35, 0.0, -0.3]}
  - {name: leaf_3, type: box, size: [0.16, 0.14, 0.006], xyz: [-0.58, 0.63, 0.85], rpy: [-0.35, 0.0, -0.3]}
  - {name: leaf_4, type: box, size: [0.16, 0.14, 0.006], xyz: [-0.36, 0.63, 0.25], rpy: [-0.35, 0.0, 0.3]}
  - {name: leaf_5, type: box, size: [0.16, 0.14, 0.006], xyz: [0.40, 0.63, 0.38], rpy: [-0.35, 0.0, -0.3]}
  - {name: leaf_6, type: box, size: [0.16, 0.14, 0.006], xyz: [0.62, 0.63, 0.62], rpy: [-0.35, 0.0, 0.3]}
  - {name: leaf_7, type: box, size: [0.16, 0.14, 0.006], xyz: [0.58, 0.63, 0.25], rpy: [-0.35, 0.0, -0.3]}
  - {name: leaf_8, type: box, size: [0.16, 0.14, 0.006], xyz: [0.36, 0.63, 0.85], rpy: [-0.35, 0.0, 0.3]}
  - {name: leaf_9, type: box, size: [0.16, 0.14, 0.006], xyz: [-0.05, 0.63, 0.93], rpy: [-0.35, 0.0, 0.3]}
  - {name: leaf_10, type: box, size: [0.16, 0.14, 0.006], xyz: [0.08, 0.63, 0.16], rpy: [-0.35, 0.0, -0.3]}

fruit:
  # waves 0-5: the hand-overs
  - {name: f01, xyz: [-0.15, 0.45, 0.75], rpy: [-1.5708, 0.0, 0.0], assign_to: left_arm, priority: 0}
  - {name: f02, xyz: [0.00, 0.45, 0.65], rpy: [-1.5708, 0.0, 0.0], assign_to: right_arm, priority: 0, wave: 1}
  - {name: f03, xyz: [0.05, 0.45, 0.80], rpy: [-1.5708, 0.0, 0.0], assign_to: left_arm, priority: 0, wave: 2}
  - {name: f04, xyz: [-0.10, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], assign_to: right_arm, priority: 0, wave: 3}
  - {name: f05, xyz: [0.20, 0.45, 0.75], rpy: [-1.5708, 0.0, 0.0], assign_to: left_arm, priority: 0, wave: 4}
  - {name: f06, xyz: [0.10, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], assign_to: right_arm, priority: 0, wave: 5}
  # wave 6: the bulk, for either arm
  - {name: f07, xyz: [-0.25, 0.45, 0.62], rpy: [-1.5708, 0.0, 0.0], priority: 2, wave: 6}
  - {name: f08, xyz: [-0.25, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], priority: 2, wave: 6}
  - {name: f09, xyz: [0.28, 0.45, 0.62], rpy: [-1.5708, 0.0, 0.0], priority: 2, wave: 6}
  - {name: f10, xyz: [0.25, 0.45, 0.40], rpy: [-1.5708, 0.0, 0.0], priority: 2, wave: 6}
  - {name: f11, xyz: [0.10, 0.47, 0.32], rpy: [-1.5708, 0.0, 0.0], priority: 2, wave: 6}
  - {name: f12, xyz: [-0.10, 0.44, 0.32], rpy: [-1.5708, 0.0, 0.0], priority: 2, wave: 6}
  - {name: f13, xyz: [0.00, 0.45, 0.90], rpy: [-1.5708, 0.0, 0.0], priority: 2, wave: 6}
  - {name: f14, xyz: [-0.35, 0.45, 0.60], rpy: [-1.5708, 0.0, 0.0], priority: 1, wave: 6}
  - {name: f15, xyz: [-0.40, 0.45, 0.80], rpy: [-1.5708, 0.0, 0.0], priority: 1, wave: 6}
  - {name: f16, xyz: [0.40, 0.45, 0.65], rpy: [-1.5708, 0.0, 0.0], priority: 1, wave: 6}
  - {name: f17, xyz: [-0.42, 0.45, 0.35], rpy: [-1.5708, 0.0, 0.0], priority: 1, wave: 6}
  - {name: f18, xyz: [-0.55, 0.45, 0.55], rpy: [-1.5708, 0.0, 0.0], priority: 0, wave: 6}
  - {name: f19, xyz: [-0.65, 0.45, 0.75], rpy: [-1.5708, 0.0, 0.0], priority: 0, wave: 6}
  - {name: f20, xyz: [-0.60, 0.45, 0.35], rpy: [-1.5708, 0.0, 0.0], priority: 0, wave: 6}
  - {name: f21, xyz: [0.55, 0.45, 0.80], rpy: [-1.5708, 0.0, 0.0], priority: 0, wave: 6}
  - {name: f22, xyz: [0.68, 0.45, 0.55], rpy: [-1.5708, 0.0, 0.0], priority: 0, wave: 6}
  - {name: f23, xyz: [0.55, 0.45, 0.35], rpy: [-1.5708, 0.0, 0.0], priority: 0, wave: 6}
  # wave 6: out of every arm's reach (above the row; past the right arm)
  - {name: f24, xyz: [0.00, 0.50, 1.35], rpy: [-1.5708, 0.0, 0.0], priority: 2, wave: 6, expect: rejected}
  - {name: f25, xyz: [0.95, 0.45, 0.50], rpy: [-1.5708, 0.0, 0.0], priority: 2, wave: 6, expect: rejected}

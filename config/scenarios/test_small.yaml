# A tiny harvest for the end-to-end test (test/python/test_demo.py) and a quick look: one stem, three fruit the
# arms reach (each only by one arm, apart from each other), one that no arm reaches. Format: docs/demo.md (a fruit
# without `expect` is expected `reached`).
name: test_small
description: Three fruit, one per side and one in the middle, and one out of reach.
planner: rrt
timeout: 90

canopy:
  - {name: stem, type: cylinder, radius: 0.012, length: 0.86, xyz: [0.0, 0.70, 0.45]}

fruit:
  - {name: left_side, xyz: [-0.55, 0.45, 0.55], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: right_side, xyz: [0.55, 0.45, 0.80], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: middle, xyz: [0.00, 0.45, 0.60], rpy: [-1.5708, 0.0, 0.0], wave: 1, expect: reached}
  - {name: too_far, xyz: [0.95, 0.45, 0.50], rpy: [-1.5708, 0.0, 0.0], expect: rejected}

# A row of 32 fruit for either arm (make bench: bench/throughput_benchmark), spread along a tomato row in front of
# both arms of the default cell: 16 columns from x = -0.72 to 0.72 m, two fruit per column (the odd columns 5 cm
# higher), all sent at once (one wave), priority 0, in file order from left to right. A grow bag lies under the row.
# Format: docs/demo.md; every pose is the tool link's (tool0) in `world`, pointing into the row (+y).
#
# Every fruit is reachable by at least one arm: Cell.naive_plan from home (with the grow bag added) succeeds for
# the left arm alone at x <= -0.53 and on the upper fruit up to x = -0.24, the right arm alone at x >= 0.53 and on
# the upper fruit from x = 0.34, both arms in between (checked when the file was written).
name: row30
description: >
  32 fruit for either arm along a row in front of both arms; the arms share the middle of the row and each has
  its own end.
planner: birrt
timeout: 400

canopy:
  - {name: grow_bag, type: box, size: [1.6, 0.22, 0.12], xyz: [0.0, 0.72, 0.06]}

fruit:
  - {name: r01, xyz: [-0.720, 0.45, 0.40], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r02, xyz: [-0.720, 0.45, 0.72], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r03, xyz: [-0.624, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r04, xyz: [-0.624, 0.45, 0.77], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r05, xyz: [-0.528, 0.45, 0.40], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r06, xyz: [-0.528, 0.45, 0.72], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r07, xyz: [-0.432, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r08, xyz: [-0.432, 0.45, 0.77], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r09, xyz: [-0.336, 0.45, 0.40], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r10, xyz: [-0.336, 0.45, 0.72], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r11, xyz: [-0.240, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r12, xyz: [-0.240, 0.45, 0.77], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r13, xyz: [-0.144, 0.45, 0.40], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r14, xyz: [-0.144, 0.45, 0.72], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r15, xyz: [-0.048, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r16, xyz: [-0.048, 0.45, 0.77], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r17, xyz: [0.048, 0.45, 0.40], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r18, xyz: [0.048, 0.45, 0.72], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r19, xyz: [0.144, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r20, xyz: [0.144, 0.45, 0.77], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r21, xyz: [0.240, 0.45, 0.40], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r22, xyz: [0.240, 0.45, 0.72], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r23, xyz: [0.336, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r24, xyz: [0.336, 0.45, 0.77], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r25, xyz: [0.432, 0.45, 0.40], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r26, xyz: [0.432, 0.45, 0.72], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r27, xyz: [0.528, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r28, xyz: [0.528, 0.45, 0.77], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r29, xyz: [0.624, 0.45, 0.40], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r30, xyz: [0.624, 0.45, 0.72], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r31, xyz: [0.720, 0.45, 0.45], rpy: [-1.5708, 0.0, 0.0], expect: reached}
  - {name: r32, xyz: [0.720, 0.45, 0.77], rpy: [-1.5708, 0.0, 0.0], expect: reached}

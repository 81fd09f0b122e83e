# The desktop assembly of Cheng et al., RA-L 2020, Section II and footnote 1 (and Section VI.A):
# three unordered subtasks, each with a unique action order, so 3! = 6 plans. The robot delivers the tools.
name: desktop_assembly
description: >-
  Assemble a desktop: install a CPU fan, install a system fan, tape the cables, in any order.
  The robot delivers screwdrivers A and B and the scissors to the handover point.
motions: [fetching, receiving, screwing, taping, cutting]
objects: [cpu_fan, system_fan, screwdriver_a, screwdriver_b, scissors, cables, tape]
# Nominal durations (s) by analogy with the card-task recordings of actor A (../shared/data/card_task, train
# split, 20 Hz clips): fetching and receiving = a "take" (1.5 s, mean of the six take actions) plus "bring item
# back" (1.2 s); screwing = "cut out Baymax" (6.95 s), the longest two-handed fine manipulation; taping = "put glue
# on Baymax" (4.85 s); cutting the tape = "draw lines" (2.40 s), one short stroke.
actions:
  H1: {motion: fetching, object: cpu_fan, description: fetching the CPU fan, duration: 2.7}
  H2: {motion: receiving, object: screwdriver_a, description: receiving screwdriver A, duration: 2.7}
  H3: {motion: screwing, object: cpu_fan, description: screwing the CPU fan, duration: 7.0}
  H4: {motion: fetching, object: system_fan, description: fetching the system fan, duration: 2.7}
  H5: {motion: receiving, object: screwdriver_b, description: receiving screwdriver B, duration: 2.7}
  H6: {motion: screwing, object: system_fan, description: screwing the system fan, duration: 7.0}
  H7: {motion: taping, object: cables, description: taping the cables, duration: 4.9}
  H8: {motion: receiving, object: scissors, description: receiving scissors, duration: 2.7}
  H9: {motion: cutting, object: tape, description: cutting the tape, duration: 2.4}
robot_actions:
  R1: {motion: delivering, object: screwdriver_a, description: delivering screwdriver A}
  R2: {motion: delivering, object: screwdriver_b, description: delivering screwdriver B}
  R3: {motion: delivering, object: scissors, description: delivering scissors}
subtasks:
  install_cpu_fan:
    description: installing a CPU fan
    steps: [H1, {action: H2, needs: R1}, H3]
  install_system_fan:
    description: installing a system fan
    steps: [H4, {action: H5, needs: R2}, H6]
  tape_cables:
    description: taping cables
    steps: [H7, {action: H8, needs: R3}, H9]

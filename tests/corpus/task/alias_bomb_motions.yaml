# expect: expands
name: mini
description: a small valid task
motions:
  - &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]
  - &l1 [*l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0]
  - &l2 [*l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1]
  - &l3 [*l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2]
  - &l4 [*l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3]
  - &l5 [*l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4]
  - &l6 [*l5, *l5, *l5, *l5, *l5, *l5, *l5, *l5, *l5, *l5]
  - &l7 [*l6, *l6, *l6, *l6, *l6, *l6, *l6, *l6, *l6, *l6]
objects: [part, lid, tool]
actions:
  fetch_part: {motion: fetching, object: part, duration: 2.0}
  screw_part: {motion: screwing, object: part, duration: 5.0}
  fetch_lid: {motion: fetching, object: lid, duration: 2.0}
robot_actions:
  deliver_tool: {motion: delivering, object: tool}
subtasks:
  mount_part:
    steps: [fetch_part, {action: screw_part, needs: deliver_tool}]
  place_lid:
    steps: [fetch_lid]
precedence:
  - [mount_part, place_lid]

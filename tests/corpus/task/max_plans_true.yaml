# expect: max_plans; integer; bool
name: mini
description: a small valid task
motions: [fetching, screwing]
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
max_plans: true

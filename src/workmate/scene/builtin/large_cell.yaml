# The paper's "relatively large space" (Cheng et al., RA-L 2020, Section VI.B: "the robot and the human worked in
# a relatively large space"): the same desktop assembly, the LR Mate 200iD/7L not across the table from the worker
# but to their right, 0.95 m to the side, with its tools beside it, so that the handover point lies between them,
# far from the hands at work. The paper gives no dimensions: every number is an assumption, noted next to it.
# World frame as in desktop_cell: x to the worker's right, y away from the worker, z up, metres; origin on the floor
# below the middle of the worker's edge of the table.
name: large_cell
description: >-
  Large cell: the desktop assembly on a long bench, the worker at its near edge, the LR Mate 200iD/7L 0.95 m to the
  worker's right with its tools beside it, the parts to the worker's left, the handover point between robot and
  worker, about 0.46 m from the working area.
table:
  # A standing workbench as in desktop_cell (0.90 m), 2.4 m long and 0.8 m deep (assumed).
  height: 0.90
  x: [-1.00, 1.40]
  y: [0.00, 0.80]
robot:
  model: fanuc_lrmate200id7l
  # On the bench, 0.95 m to the worker's right and 0.45 m in from the near edge (assumed).
  base: [0.95, 0.45, 0.90]
  reach: 0.911
human:
  # As in desktop_cell.
  base: [0.00, -0.15, 0.00]
  facing: [0.0, 1.0]
# As in desktop_cell: in front of the worker, 0.18 m in from the edge.
working_area: [0.00, 0.18, 0.90]
# The tool stand: 0.10 m above the bench, 0.40 m to the worker's right, about 0.66 m from the right shoulder (the
# reach of desktop_cell's) and 0.56 m from the robot's base axis; 0.46 m from the working area (assumed).
handover: [0.40, 0.38, 1.00]
objects:
  # Part area, to the worker's left within arm's reach (mirrored from desktop_cell, so that reaching for a tool at
  # the handover point, to the right, does not look like fetching a part).
  cpu_fan:
    description: CPU fan (cooler), mounted on the CPU socket of the chassis
    position: [-0.36, 0.10, 0.935]
    area: parts
    place: [0.00, 0.22, 0.935]
  system_fan:
    description: 80 mm system (case) fan, mounted on the chassis wall
    position: [-0.40, 0.26, 0.9125]
    area: parts
    place: [-0.14, 0.14, 0.9125]
  # Tool area beside the robot, on the far side from the worker, 0.30-0.37 m from its base (assumed).
  screwdriver_a:
    description: screwdriver A
    position: [1.25, 0.55, 0.915]
    area: tools
  screwdriver_b:
    description: screwdriver B
    position: [1.20, 0.68, 0.915]
    area: tools
  scissors:
    description: scissors
    position: [1.05, 0.75, 0.905]
    area: tools
  # In the working area, as in desktop_cell.
  cables:
    description: a bunch of cables in the chassis
    position: [0.12, 0.20, 0.95]
    area: work
  tape:
    description: insulating tape (roll), cut after wrapping the cables
    position: [0.14, 0.10, 0.91]
    area: work

# The desktop assembly cell of Cheng et al., RA-L 2020, Section VI.A-B: a worker and a FANUC LR Mate 200iD/7L on
# opposite sides of one table; a part area (CPU fan, system fan) within the worker's reach, a tool area
# (screwdrivers A and B, scissors) near the robot, which hands the tools over; a Kinect V2 beside the table.
# The paper gives no dimensions, so every number below is an assumption from a physical fact, noted next to it.
# World frame: x to the worker's right, y away from the worker across the table, z up, metres. Origin: on the
# floor below the middle of the table's near (worker's) edge.
name: desktop_cell
description: >-
  Desktop assembly cell: a standing workbench, the worker at the near edge, the LR Mate 200iD/7L at the far edge,
  parts to the worker's right, tools beside the robot, the working area in front of the worker.
table:
  # Standing workbench for light assembly: ergonomic guidance puts the work surface 5-15 cm below standing elbow
  # height (about 1.0-1.1 m for adults), i.e. 0.90-0.95 m; 0.90 m, a common workbench height, is assumed.
  height: 0.90
  # A common 1.2 m x 0.8 m workbench top (assumed).
  x: [-0.60, 0.60]
  y: [0.00, 0.80]
robot:
  model: fanuc_lrmate200id7l
  # Mounted on the table top at the middle of the far edge; its base footprint is about 0.19 m square (FANUC
  # data sheet, approximately), so its J1 axis sits 0.10 m in from the edge (assumed).
  base: [0.00, 0.70, 0.90]
  # Maximum reach 911 mm (FANUC LR Mate 200iD/7L data sheet).
  reach: 0.911
human:
  # The worker stands at the near edge, facing the robot: the front of the body about 0.03 m from the edge and
  # the Kinect spine joints about 0.12 m behind the chest surface (half a typical adult chest depth of about
  # 0.24 m), so the floor point below the pelvis is 0.15 m behind the edge (assumed).
  base: [0.00, -0.15, 0.00]
  facing: [0.0, 1.0]
# Centre of the working area on the table top (the desktop chassis lies there): straight in front of the worker,
# 0.18 m in from the edge, about 0.3 m forward of the shoulders, where the hands work with bent elbows (assumed).
working_area: [0.00, 0.18, 0.90]
# Where the robot sets the tools down for the worker (a tool stand): 0.10 m above the table top, to the worker's
# right front, 0.37 m horizontally from the robot base axis, and about 0.66 m from the worker's right shoulder, a
# comfortable reach with the arm nearly outstretched (assumed). Chosen among candidate points by six simulated
# safety-loop trials each (trajectory prediction off; first compared on S1..S6, then confirmed on six validation
# subjects, none of S1..S8; a one-off study, not a project command) so that the robot setting a tool down there keeps clear of a
# person working at the chassis by more than d_min + the largest calibrated prediction radius (0.10 + 0.13 m),
# and the person's hand at the tool keeps clear of the robot's fixed base. Earlier points, 0.3 m nearer the
# working area or nearer the base, left the robot hovering at that boundary or the hand within 2 cm of the base;
# one farther right, nearer the parts, made reaching for a tool look like fetching a fan to the recognizer.
handover: [0.30, 0.48, 1.00]
objects:
  # Part area, to the worker's right within arm's reach (assumed). Heights: centre above the table top by half
  # the object's height. A boxed CPU cooler is about 0.07 m tall; an 80 mm case fan lying flat is 25 mm thick.
  cpu_fan:
    description: CPU fan (cooler), mounted on the CPU socket of the chassis
    position: [0.36, 0.10, 0.935]
    area: parts
    place: [0.00, 0.22, 0.935]
  system_fan:
    description: 80 mm system (case) fan, mounted on the chassis wall
    position: [0.40, 0.26, 0.9125]
    area: parts
    place: [0.14, 0.14, 0.9125]
  # Tool area beside the robot, on the worker's left across the table (assumed): the robot picks the tools there,
  # 0.31-0.41 m from its base. A screwdriver lying flat has its axis about 15 mm above the table (30 mm handle),
  # scissors about 5 mm.
  screwdriver_a:
    description: screwdriver A
    position: [-0.40, 0.62, 0.915]
    area: tools
  screwdriver_b:
    description: screwdriver B
    position: [-0.30, 0.62, 0.915]
    area: tools
  scissors:
    description: scissors
    position: [-0.35, 0.48, 0.905]
    area: tools
  # In the working area (assumed): the cable bundle inside the chassis, about 5 cm above the table top, left of the
  # fan mounts; the roll of tape beside it (a roll of 19 mm insulating tape lying flat is about 20 mm tall), where
  # the tape is cut after wrapping.
  cables:
    description: a bunch of cables in the chassis
    position: [-0.12, 0.20, 0.95]
    area: work
  tape:
    description: insulating tape (roll), cut after wrapping the cables
    position: [-0.14, 0.10, 0.91]
    area: work

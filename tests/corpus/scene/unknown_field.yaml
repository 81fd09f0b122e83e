# expect: tabel; unknown field; allowed fields
name: cell
tabel: {height: 0.90, x: [-0.60, 0.60], y: [0.00, 0.80]}
robot: {model: fanuc_lrmate200id7l, base: [0.00, 0.70, 0.90], reach: 0.911}
human: {base: [0.00, -0.15, 0.00], facing: [0.0, 1.0]}
working_area: [0.00, 0.18, 0.90]
handover: [0.30, 0.48, 1.00]
objects:
  cpu_fan: {position: [0.36, 0.10, 0.935], area: parts, place: [0.00, 0.22, 0.935]}
  system_fan: {position: [0.40, 0.26, 0.9125], area: parts, place: [0.14, 0.14, 0.9125]}
  screwdriver_a: {position: [-0.40, 0.62, 0.915], area: tools}
  screwdriver_b: {position: [-0.30, 0.62, 0.915], area: tools}
  scissors: {position: [-0.35, 0.48, 0.905], area: tools}
  cables: {position: [-0.12, 0.20, 0.95], area: work}
  tape: {position: [-0.14, 0.10, 0.91], area: work}

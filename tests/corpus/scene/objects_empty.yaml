# expect: objects; no objects
name: cell
table: {height: 0.90, x: [-0.60, 0.60], y: [0.00, 0.80]}
robot: {model: fanuc_lrmate200id7l, base: [0.00, 0.70, 0.90], reach: 0.911}
human: {base: [0.00, -0.15, 0.00], facing: [0.0, 1.0]}
working_area: [0.00, 0.18, 0.90]
handover: [0.30, 0.48, 1.00]
objects: {}

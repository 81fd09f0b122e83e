# expect: inference; unknown kind; 'tree'; auto, plans, lattice
name: t
motions: [m]
objects: [o]
actions:
  a: {motion: m, object: o}
subtasks:
  s: {steps: [a]}
inference: tree

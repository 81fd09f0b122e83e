# expect: max_reference_cells; 42,000 reference elements
name: unordered_7
inference: plans  # listed plans only: past the budgets it is refused, not sent to the lattice
motions: [fetching]
objects: [p0, p1, p2, p3, p4, p5, p6]
actions:
  fetching_0: {motion: fetching, object: p0, duration: 600.0}
  fetching_1: {motion: fetching, object: p1, duration: 600.0}
  fetching_2: {motion: fetching, object: p2, duration: 600.0}
  fetching_3: {motion: fetching, object: p3, duration: 600.0}
  fetching_4: {motion: fetching, object: p4, duration: 600.0}
  fetching_5: {motion: fetching, object: p5, duration: 600.0}
  fetching_6: {motion: fetching, object: p6, duration: 600.0}
subtasks:
  s0: {steps: [fetching_0]}
  s1: {steps: [fetching_1]}
  s2: {steps: [fetching_2]}
  s3: {steps: [fetching_3]}
  s4: {steps: [fetching_4]}
  s5: {steps: [fetching_5]}
  s6: {steps: [fetching_6]}

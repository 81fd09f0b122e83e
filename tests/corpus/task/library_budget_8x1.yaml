# expect: max_reference_cells; 40,320 plans; cells; MB; per frame
name: unordered_8
inference: plans  # listed plans only: past the budgets it is refused, not sent to the lattice
motions: [fetching]
objects: [p0, p1, p2, p3, p4, p5, p6, p7]
actions:
  fetching_0: {motion: fetching, object: p0, duration: 20.0}
  fetching_1: {motion: fetching, object: p1, duration: 20.0}
  fetching_2: {motion: fetching, object: p2, duration: 20.0}
  fetching_3: {motion: fetching, object: p3, duration: 20.0}
  fetching_4: {motion: fetching, object: p4, duration: 20.0}
  fetching_5: {motion: fetching, object: p5, duration: 20.0}
  fetching_6: {motion: fetching, object: p6, duration: 20.0}
  fetching_7: {motion: fetching, object: p7, duration: 20.0}
subtasks:
  s0: {steps: [fetching_0]}
  s1: {steps: [fetching_1]}
  s2: {steps: [fetching_2]}
  s3: {steps: [fetching_3]}
  s4: {steps: [fetching_4]}
  s5: {steps: [fetching_5]}
  s6: {steps: [fetching_6]}
  s7: {steps: [fetching_7]}
max_plans: 40320

# expect: max_reference_cells; 362,880 plans; 118 M cells
name: unordered_9
inference: plans  # listed plans only: past the budgets it is refused, not sent to the lattice
motions: [fetching, placing, screwing]
objects: [p0, p1, p2, p3, p4, p5, p6, p7, p8]
actions:
  fetching_0: {motion: fetching, object: p0, duration: 4.0}
  placing_0: {motion: placing, object: p0, duration: 4.0}
  screwing_0: {motion: screwing, object: p0, duration: 4.0}
  fetching_1: {motion: fetching, object: p1, duration: 4.0}
  placing_1: {motion: placing, object: p1, duration: 4.0}
  screwing_1: {motion: screwing, object: p1, duration: 4.0}
  fetching_2: {motion: fetching, object: p2, duration: 4.0}
  placing_2: {motion: placing, object: p2, duration: 4.0}
  screwing_2: {motion: screwing, object: p2, duration: 4.0}
  fetching_3: {motion: fetching, object: p3, duration: 4.0}
  placing_3: {motion: placing, object: p3, duration: 4.0}
  screwing_3: {motion: screwing, object: p3, duration: 4.0}
  fetching_4: {motion: fetching, object: p4, duration: 4.0}
  placing_4: {motion: placing, object: p4, duration: 4.0}
  screwing_4: {motion: screwing, object: p4, duration: 4.0}
  fetching_5: {motion: fetching, object: p5, duration: 4.0}
  placing_5: {motion: placing, object: p5, duration: 4.0}
  screwing_5: {motion: screwing, object: p5, duration: 4.0}
  fetching_6: {motion: fetching, object: p6, duration: 4.0}
  placing_6: {motion: placing, object: p6, duration: 4.0}
  screwing_6: {motion: screwing, object: p6, duration: 4.0}
  fetching_7: {motion: fetching, object: p7, duration: 4.0}
  placing_7: {motion: placing, object: p7, duration: 4.0}
  screwing_7: {motion: screwing, object: p7, duration: 4.0}
  fetching_8: {motion: fetching, object: p8, duration: 4.0}
  placing_8: {motion: placing, object: p8, duration: 4.0}
  screwing_8: {motion: screwing, object: p8, duration: 4.0}
subtasks:
  s0: {steps: [fetching_0, placing_0, screwing_0]}
  s1: {steps: [fetching_1, placing_1, screwing_1]}
  s2: {steps: [fetching_2, placing_2, screwing_2]}
  s3: {steps: [fetching_3, placing_3, screwing_3]}
  s4: {steps: [fetching_4, placing_4, screwing_4]}
  s5: {steps: [fetching_5, placing_5, screwing_5]}
  s6: {steps: [fetching_6, placing_6, screwing_6]}
  s7: {steps: [fetching_7, placing_7, screwing_7]}
  s8: {steps: [fetching_8, placing_8, screwing_8]}
max_plans: 400000

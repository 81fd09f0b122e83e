# expect: lattice of done-subtask sets; nodes; budget of 15,000,000 cells
name: unordered_12_long
motions: [fetching]
objects: [p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11]
actions:
  fetching_0: {motion: fetching, object: p0, duration: 600.0}
  fetching_1: {motion: fetching, object: p1, duration: 600.0}
  fetching_2: {motion: fetching, object: p2, duration: 600.0}
  fetching_3: {motion: fetching, object: p3, duration: 600.0}
  fetching_4: {motion: fetching, object: p4, duration: 600.0}
  fetching_5: {motion: fetching, object: p5, duration: 600.0}
  fetching_6: {motion: fetching, object: p6, duration: 600.0}
  fetching_7: {motion: fetching, object: p7, duration: 600.0}
  fetching_8: {motion: fetching, object: p8, duration: 600.0}
  fetching_9: {motion: fetching, object: p9, duration: 600.0}
  fetching_10: {motion: fetching, object: p10, duration: 600.0}
  fetching_11: {motion: fetching, object: p11, duration: 600.0}
subtasks:
  s0: {steps: [fetching_0]}
  s1: {steps: [fetching_1]}
  s2: {steps: [fetching_2]}
  s3: {steps: [fetching_3]}
  s4: {steps: [fetching_4]}
  s5: {steps: [fetching_5]}
  s6: {steps: [fetching_6]}
  s7: {steps: [fetching_7]}
  s8: {steps: [fetching_8]}
  s9: {steps: [fetching_9]}
  s10: {steps: [fetching_10]}
  s11: {steps: [fetching_11]}

# expect: lattice of done-subtask sets; chunks; 1,000,000; at least 116,280 plans
name: unordered_21
motions: [fetching]
objects: [p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11, p12, p13, p14, p15, p16, p17, p18, p19, p20]
actions:
  fetching_0: {motion: fetching, object: p0}
  fetching_1: {motion: fetching, object: p1}
  fetching_2: {motion: fetching, object: p2}
  fetching_3: {motion: fetching, object: p3}
  fetching_4: {motion: fetching, object: p4}
  fetching_5: {motion: fetching, object: p5}
  fetching_6: {motion: fetching, object: p6}
  fetching_7: {motion: fetching, object: p7}
  fetching_8: {motion: fetching, object: p8}
  fetching_9: {motion: fetching, object: p9}
  fetching_10: {motion: fetching, object: p10}
  fetching_11: {motion: fetching, object: p11}
  fetching_12: {motion: fetching, object: p12}
  fetching_13: {motion: fetching, object: p13}
  fetching_14: {motion: fetching, object: p14}
  fetching_15: {motion: fetching, object: p15}
  fetching_16: {motion: fetching, object: p16}
  fetching_17: {motion: fetching, object: p17}
  fetching_18: {motion: fetching, object: p18}
  fetching_19: {motion: fetching, object: p19}
  fetching_20: {motion: fetching, object: p20}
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
  s12: {steps: [fetching_12]}
  s13: {steps: [fetching_13]}
  s14: {steps: [fetching_14]}
  s15: {steps: [fetching_15]}
  s16: {steps: [fetching_16]}
  s17: {steps: [fetching_17]}
  s18: {steps: [fetching_18]}
  s19: {steps: [fetching_19]}
  s20: {steps: [fetching_20]}
precedence:
  - [s0, s1]
  - [s0, s2]
  - [s0, s3]
  - [s0, s4]
  - [s0, s5]
  - [s0, s6]
  - [s0, s7]
  - [s0, s8]
  - [s0, s9]
  - [s0, s10]
  - [s0, s11]
  - [s0, s12]
  - [s0, s13]
  - [s0, s14]
  - [s0, s15]
  - [s0, s16]
  - [s0, s17]
  - [s0, s18]
  - [s0, s19]
  - [s0, s20]

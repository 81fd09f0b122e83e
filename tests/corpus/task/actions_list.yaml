# expect: actions; mapping of names
name: t
motions: [m]
objects: [o]
actions: [a, b]
subtasks: {s: {steps: [a]}}

# expect: expected a mapping; list
- name
- motions

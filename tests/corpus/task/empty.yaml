# expect: expected a mapping of task fields; NoneType

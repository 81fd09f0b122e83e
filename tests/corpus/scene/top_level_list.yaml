# expect: expected a mapping; list
- table
- robot

# expect: expected a mapping; int
42

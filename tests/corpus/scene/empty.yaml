# expect: expected a mapping of scene fields

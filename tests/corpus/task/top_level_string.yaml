# expect: expected a mapping; str
just some text

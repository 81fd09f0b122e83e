# expect: expected a mapping
# nothing here
# at all

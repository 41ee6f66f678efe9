- just
- a list
# expect: 1:1 a suite must be a mapping (name:, environments:, ...)

# Upper bound of decoder task conditioning (issue 9, hypothesis 6): expert queries and task heads chosen by the
# label in training (inference still uses the prototype).
model:
  selection: teacher

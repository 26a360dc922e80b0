# The state layout (issue 9, hypothesis 4): a presence flag per object kind beside the object slots.
data:
  presence_flags: true

# Training length (issue 9, hypothesis 2): 12000 steps (the cosine decay stretches over all of them).
train:
  steps: 12000

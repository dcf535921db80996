# Supportive behaviours the single-agent learner offers at each leaf of the stool (a label set).
name: stool labels
kind: labels
behaviours: [bring leg, bring seat, bring rail, bring screws, hold, no action]
no_action: no action
labels:
  leg 1: [bring leg]
  leg 2: [bring leg]
  leg 3: [bring leg, hold]
  attach seat: [bring seat, hold]
  gather parts footrest: [bring rail, bring screws]
  attach footrest: [hold]
rules: []

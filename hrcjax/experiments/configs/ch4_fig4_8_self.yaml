# Thesis Fig 4.8, baseline curve: trained and tested on task 1 (chair_simple_reversed), noisy
# signatures, user 1, 5 labelled trajectories. Reproduces
# hrcjax.experiments.ch4.EXPERIMENTS["fig4_8_self"] under the "thesis" profile.
kind: supportive
name: ch4_fig4_8_self
seed: 0

task: chair_simple_reversed
observation: signature
num_features: 5
num_train: 500
states: [2, 4, 8, 16, 32, 64, 128, 256]
runs: 10
em: {iters: 10, tol: 0.01, tol_scale: total, restarts: 1, init: hmmlearn}  # hmmlearn's EM

evaluations:
  - name: fig4_8_self
    title: "Fig 4.8 baseline: trained and tested on task 1"
    preferences: user1
    label_counts: [5]
    rule: single
    mode: strict
    first_row: 1

# Thesis Sec 4.1 (Figs 4.5, 4.6, and the transfer curves of Figs 4.8 and 4.9): noisy leaf
# signatures on the simple chair (task 0). The four evaluations share one task model per
# (K, run): it is trained once on chair_simple and scored for user 1, user 2 and, trained on
# task 0, on tasks 1 and 2. Reproduces hrcjax.experiments.ch4.EXPERIMENTS fig4_5, fig4_6,
# fig4_8_transfer and fig4_9_transfer under the "thesis" profile (hmmlearn's EM, scored
# from leaf 2).
kind: supportive
name: ch4_sec41
seed: 0

task: chair_simple
observation: signature
num_features: 5
num_train: 500
states: [2, 4, 8, 16, 32, 64, 128, 256]
runs: 10
em:                          # hmmlearn's defaults (Sec 4.1.3: "on top of ... hmm_learn")
  iters: 10                  # n_iter
  tol: 0.01                  # tol, on the gain of the total log-likelihood
  tol_scale: total
  restarts: 1
  init: hmmlearn             # uniform start and transitions, normalised uniform emissions

# defaults of every evaluation
rule: single
mode: strict
first_row: 1                 # the thesis profile: Eq 4.3 conditions on y_1..t
labelled: random
num_test: 1

evaluations:
  - name: fig4_5
    title: "Fig 4.5: user 1, noisy signatures"
    preferences: user1
    label_counts: [3, 5, 10, 20]
  - name: fig4_6
    title: "Fig 4.6: user 2, noisy signatures"
    preferences: user2
    label_counts: [3, 5, 10, 20]
  - name: fig4_8_transfer
    title: "Fig 4.8: trained on task 0, tested on task 1"
    preferences: user1
    test_task: chair_simple_reversed
    label_counts: [5]
  - name: fig4_9_transfer
    title: "Fig 4.9: trained on task 0, tested on task 2"
    preferences: user1
    test_task: chair_simple_parallel
    label_counts: [5]

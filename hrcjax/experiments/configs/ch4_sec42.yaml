# Thesis Sec 4.2 (Figs 4.12 and 4.13): object-presence features on the chair (Fig 4.11), 350
# training trajectories, threshold rule with tolerant error counting. Both evaluations share
# one task model per (K, run); SB' (Fig 4.13) is scored at K = 128 only. Reproduces
# hrcjax.experiments.ch4.EXPERIMENTS fig4_12 and fig4_13_sbprime under the "thesis" profile:
# hmmlearn's EM, scored from leaf 2 and the covering labelled set.
kind: supportive
name: ch4_sec42
seed: 0

task: chair
observation: objects
objects: cumulative          # an object once brought stays present (Ch 5 relies on it)
num_train: 350
states: [2, 4, 8, 16, 32, 64, 128, 256]
runs: 10
em:                          # hmmlearn's defaults (Sec 4.1.3: "on top of ... hmm_learn")
  iters: 10                  # n_iter
  tol: 0.01                  # tol, on the gain of the total log-likelihood
  tol_scale: total
  restarts: 1
  init: hmmlearn             # uniform start and transitions, normalised uniform emissions

# defaults of every evaluation
rule: threshold
mode: tolerant
first_row: 1
labelled: cover              # "a decided-upon set of trajectories ... chosen to cover" (3, 5)
cover_upto: 5
cover_history: 1
num_test: 1

evaluations:
  - name: fig4_12
    title: "Fig 4.12: SB, object features"
    preferences: SB
    label_counts: [3, 5, 10]
    baseline: true           # the random baseline of Sec 4.2
  - name: fig4_13_sbprime
    title: "Fig 4.13: SB', object features"
    preferences: "SB'"
    label_counts: [5]
    states: [128]

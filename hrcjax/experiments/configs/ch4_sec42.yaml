# Thesis Sec 4.2 (Figs 4.12 and 4.13): object-presence features on the chair (Fig 4.11), 350
# training trajectories, threshold rule with tolerant error counting. Both evaluations share
# one task model per (K, run); SB' (Fig 4.13) is scored at K = 128 only. Reproduces
# hrcjax.experiments.ch4.EXPERIMENTS fig4_12 and fig4_13_sbprime under the "thesis" profile:
# scored from leaf 2, the data-driven EM start and the covering labelled set.
kind: supportive
name: ch4_sec42
seed: 0

task: chair
observation: objects
objects: cumulative          # an object once brought stays present (Ch 5 relies on it)
num_train: 350
states: [2, 4, 8, 16, 32, 64, 128, 256]
runs: 10
em:
  iters: 50
  tol: null
  restarts: 1
  init: data                 # hrcjax.hmm.bernoulli.data_params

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

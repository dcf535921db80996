# A supportive-behaviour sweep (thesis Chapter 4): one task HMM per number of hidden states K
# and run, trained on unlabelled trajectories of `task`; every evaluation below fits a
# preference model on its labelled trajectories and is scored on its test task.
# Run with: hrcjax sweep THIS_FILE.yaml --out results/
kind: supportive
name: my_supportive          # result folder / file prefix (default: the file's stem)
seed: 0                      # master seed

# --- the shared task model -------------------------------------------------------------
task: chair_simple           # built-in (chair_simple, chair_simple_reversed,
                             # chair_simple_parallel, chair) or a task file, e.g. tasks/my.yaml
                             # (relative to this file)
observation: signature       # signature (noisy leaf signatures, Sec 4.1) or objects (object
                             # presence, Sec 4.2: every task needs an object model, e.g. chair)
objects: cumulative          # object-presence reading: cumulative or block
num_features: 5              # signature features per leaf type
num_train: 200               # unlabelled training trajectories per run
states: [2, 4, 8, 16, 32]    # the K grid (numbers of hidden states)
runs: 10                     # independent runs per K
runs_per_unit: null          # runs of one K per work unit (null: all of them)
em:
  iters: 50                  # EM iterations
  tol: null                  # early stop on a log-likelihood gain below this (null: never)
  restarts: 1                # random restarts (the best likelihood is kept)
  init: random               # random, data (data-driven start; for object features), or
                             # hmmlearn (uniform start and transitions, random emissions)
  pseudocounts: {initial: 0, transition: 0, emission: 0}

# --- defaults of every evaluation (each may be overridden inside an evaluation) ---------
label_counts: [3, 5, 10]     # labelled trajectories (each <= num_train)
rule: single                 # single (one behaviour per step) or threshold
mode: strict                 # strict or tolerant error counting
baseline: false              # also score the random baseline
dt: 1                        # anticipation (steps ahead)
first_row: 1                 # 1: score from leaf 2 (thesis); 0: also predict leaf 1
pseudocount: 0               # preference-model pseudo-count
labelled: random             # random, or cover (the first cover_upto cover the task)
cover_upto: 5
cover_history: 1
num_test: 1                  # test trajectories per run

# --- what is scored on the task model ---------------------------------------------------
# Shorthand instead of this list: `preferences: [user1, user2]` (and optionally
# `test_task: [...]`) gives one evaluation per (preference set, test task) pair.
evaluations:
  - name: my_user1           # result file name (unique)
    title: "User 1 on the simple chair"
    preferences: user1       # built-in (user1, user2, SB, SB') or a preference file
  - name: my_user2_transfer
    preferences: user2
    test_task: chair_simple_reversed   # default: the training task
    label_counts: [5]
    states: [8, 16]          # a subset of the K grid (default: all of it)

# A model-free learning sweep (thesis Chapter 5): every algorithm is trained for `seeds`
# seeds and evaluated (Sec 5.6) after each training budget.
# Run with: hrcjax sweep THIS_FILE.yaml --out results/
kind: learning
name: my_learning            # result folder / file prefix (default: the file's stem)
seed: 0                      # master seed

task: chair                  # built-in task or a task file (relative to this file)
preferences: null            # null: each algorithm's own (joint; SB for the single agent),
                             # else a built-in preference set or a file, for every algorithm
observation: null            # null: objects+last for a task with an object model, else state;
                             # or one of objects+last, objects, state
profile: thesis              # readings of every algorithm: thesis or previous

# Algorithm names: single, single_pref, human_watch, robot_watch, communicative, hmab.
# A mapping overrides hrcjax.rl.AlgoConfig fields (alpha, gamma, greedy, r_final, ...) for
# that entry; `label` names it in the results (default: the algorithm name).
algorithms:
  - human_watch
  - robot_watch
  - name: hmab
    label: hmab_alpha05
    alpha: 0.5
  - {name: communicative, profile: previous}

budgets: [1, 5, 10, 20, 50, 100]   # training episodes, strictly increasing
seeds: 20                    # independent learners per algorithm
n_test: 5                    # random test trajectories per evaluation
protocol: checkpoint         # checkpoint: one run per seed evaluated at every budget;
                             # independent: a fresh run per seed and budget
seeds_per_unit: null         # seeds per work unit (null: all of them)

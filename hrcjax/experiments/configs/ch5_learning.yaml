# Thesis Chapter 5 (Figs 5.1-5.4): the single-agent Q-learning baseline (with and without the
# ordering preference), MAB-RL Human Watch, Robot Watch and Robot Communicative Actions, and
# HMAB-RL Human Watch on the chair (Fig 4.11) with each algorithm's own preferences (Table 5.2;
# SB for the single agent), under the thesis readings; 100 seeds, each one long run evaluated
# (Sec 5.6, 5 random test trajectories) at every training budget.
kind: learning
name: ch5_learning
seed: 0

task: chair
preferences: null            # each algorithm's own
observation: null            # objects+last (the chair has an object model)
profile: thesis

algorithms: [single, single_pref, human_watch, robot_watch, communicative, hmab]

budgets: [1, 2, 5, 10, 20, 30, 40, 50, 100, 200, 500, 1000, 2000, 5000]
seeds: 100
n_test: 5
protocol: checkpoint
seeds_per_unit: null

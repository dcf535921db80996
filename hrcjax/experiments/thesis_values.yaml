# The thesis's printed values that `hrcjax report` compares hrcjax's results to.
# Per figure / table: its section, the docs reading that explains a difference (an anchor of
# docs/reproduction.md), and per value: what it is, the value as printed, its s.d. where
# printed, the sentence (or table row) it comes from, verbatim, and how hrcjax's number is
# read from the chapter's result files (`measure`, hrcjax/experiments/report/measures.py).
thesis: the thesis's printed values that hrcjax's reproductions compare to
figures:
- id: table3_2
  chapter: ch3
  title: 'Table 3.2: results of the classification experiments (one held-out split)'
  section: 3.5.2
  reading: chapter-3-motion-primitives-and-granularity-discovery
  values:
  - id: low_2.precision.label1
    what: low, 2-class, precision, label 1
    value: 0.33
    printed: '0.33'
    quote: Precision label 1 0.33 0.50 0.81 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: low_2, metric: precision, label: 1}
  - id: low_2.precision.label0
    what: low, 2-class, precision, label 0
    value: 0.93
    printed: '0.93'
    quote: label 0 0.93 0.95 0.94 0.93 0.98
    measure:
      op: point
      file: table3_2.json
      where: {level: low_2, metric: precision, label: 0}
  - id: low_2.recall.label1
    what: low, 2-class, recall, label 1
    value: 0.29
    printed: '0.29'
    quote: Recall label 1 0.29 0.40 0.84 0.81 0.88
    measure:
      op: point
      file: table3_2.json
      where: {level: low_2, metric: recall, label: 1}
  - id: low_2.recall.label0
    what: low, 2-class, recall, label 0
    value: 0.94
    printed: '0.94'
    quote: label 0 0.94 1 0.93 0.81 0.95
    measure:
      op: point
      file: table3_2.json
      where: {level: low_2, metric: recall, label: 0}
  - id: low_2.f1.label1
    what: low, 2-class, F1, label 1
    value: 0.31
    printed: '0.31'
    quote: F1 score label 1 0.31 0.40 0.82 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: low_2, metric: f1, label: 1}
  - id: low_2.f1.label0
    what: low, 2-class, F1, label 0
    value: 0.93
    printed: '0.93'
    quote: label 0 0.93 0.98 0.93 0.93 0.97
    measure:
      op: point
      file: table3_2.json
      where: {level: low_2, metric: f1, label: 0}
  - id: low_3.precision.label1
    what: low, 3-class, precision, label 1
    value: 0.5
    printed: '0.50'
    quote: Precision label 1 0.33 0.50 0.81 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: low_3, metric: precision, label: 1}
  - id: low_3.precision.label2
    what: low, 3-class, precision, label 2
    value: 0.4
    printed: '0.40'
    quote: label 2 — 0.40 — — 0.82
    measure:
      op: point
      file: table3_2.json
      where: {level: low_3, metric: precision, label: 2}
  - id: low_3.precision.label0
    what: low, 3-class, precision, label 0
    value: 0.95
    printed: '0.95'
    quote: label 0 0.93 0.95 0.94 0.93 0.98
    measure:
      op: point
      file: table3_2.json
      where: {level: low_3, metric: precision, label: 0}
  - id: low_3.recall.label1
    what: low, 3-class, recall, label 1
    value: 0.4
    printed: '0.40'
    quote: Recall label 1 0.29 0.40 0.84 0.81 0.88
    measure:
      op: point
      file: table3_2.json
      where: {level: low_3, metric: recall, label: 1}
  - id: low_3.recall.label2
    what: low, 3-class, recall, label 2
    value: 0.43
    printed: '0.43'
    quote: label 2 — 0.43 — — 0.75
    measure:
      op: point
      file: table3_2.json
      where: {level: low_3, metric: recall, label: 2}
  - id: low_3.recall.label0
    what: low, 3-class, recall, label 0
    value: 1.0
    printed: '1'
    quote: label 0 0.94 1 0.93 0.81 0.95
    measure:
      op: point
      file: table3_2.json
      where: {level: low_3, metric: recall, label: 0}
  - id: low_3.f1.label1
    what: low, 3-class, F1, label 1
    value: 0.4
    printed: '0.40'
    quote: F1 score label 1 0.31 0.40 0.82 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: low_3, metric: f1, label: 1}
  - id: low_3.f1.label2
    what: low, 3-class, F1, label 2
    value: 0.46
    printed: '0.46'
    quote: label 2 — 0.46 — — 0.82
    measure:
      op: point
      file: table3_2.json
      where: {level: low_3, metric: f1, label: 2}
  - id: low_3.f1.label0
    what: low, 3-class, F1, label 0
    value: 0.98
    printed: '0.98'
    quote: label 0 0.93 0.98 0.93 0.93 0.97
    measure:
      op: point
      file: table3_2.json
      where: {level: low_3, metric: f1, label: 0}
  - id: intermediate_2.precision.label1
    what: intermediate, 2-class, precision, label 1
    value: 0.81
    printed: '0.81'
    quote: Precision label 1 0.33 0.50 0.81 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: intermediate_2, metric: precision, label: 1}
  - id: intermediate_2.precision.label0
    what: intermediate, 2-class, precision, label 0
    value: 0.94
    printed: '0.94'
    quote: label 0 0.93 0.95 0.94 0.93 0.98
    measure:
      op: point
      file: table3_2.json
      where: {level: intermediate_2, metric: precision, label: 0}
  - id: intermediate_2.recall.label1
    what: intermediate, 2-class, recall, label 1
    value: 0.84
    printed: '0.84'
    quote: Recall label 1 0.29 0.40 0.84 0.81 0.88
    measure:
      op: point
      file: table3_2.json
      where: {level: intermediate_2, metric: recall, label: 1}
  - id: intermediate_2.recall.label0
    what: intermediate, 2-class, recall, label 0
    value: 0.93
    printed: '0.93'
    quote: label 0 0.94 1 0.93 0.81 0.95
    measure:
      op: point
      file: table3_2.json
      where: {level: intermediate_2, metric: recall, label: 0}
  - id: intermediate_2.f1.label1
    what: intermediate, 2-class, F1, label 1
    value: 0.82
    printed: '0.82'
    quote: F1 score label 1 0.31 0.40 0.82 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: intermediate_2, metric: f1, label: 1}
  - id: intermediate_2.f1.label0
    what: intermediate, 2-class, F1, label 0
    value: 0.93
    printed: '0.93'
    quote: label 0 0.93 0.98 0.93 0.93 0.97
    measure:
      op: point
      file: table3_2.json
      where: {level: intermediate_2, metric: f1, label: 0}
  - id: high_2.precision.label1
    what: high, 2-class, precision, label 1
    value: 0.81
    printed: '0.81'
    quote: Precision label 1 0.33 0.50 0.81 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: high_2, metric: precision, label: 1}
  - id: high_2.precision.label0
    what: high, 2-class, precision, label 0
    value: 0.93
    printed: '0.93'
    quote: label 0 0.93 0.95 0.94 0.93 0.98
    measure:
      op: point
      file: table3_2.json
      where: {level: high_2, metric: precision, label: 0}
  - id: high_2.recall.label1
    what: high, 2-class, recall, label 1
    value: 0.81
    printed: '0.81'
    quote: Recall label 1 0.29 0.40 0.84 0.81 0.88
    measure:
      op: point
      file: table3_2.json
      where: {level: high_2, metric: recall, label: 1}
  - id: high_2.recall.label0
    what: high, 2-class, recall, label 0
    value: 0.81
    printed: '0.81'
    quote: label 0 0.94 1 0.93 0.81 0.95
    measure:
      op: point
      file: table3_2.json
      where: {level: high_2, metric: recall, label: 0}
  - id: high_2.f1.label1
    what: high, 2-class, F1, label 1
    value: 0.81
    printed: '0.81'
    quote: F1 score label 1 0.31 0.40 0.82 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: high_2, metric: f1, label: 1}
  - id: high_2.f1.label0
    what: high, 2-class, F1, label 0
    value: 0.93
    printed: '0.93'
    quote: label 0 0.93 0.98 0.93 0.93 0.97
    measure:
      op: point
      file: table3_2.json
      where: {level: high_2, metric: f1, label: 0}
  - id: high_3.precision.label1
    what: high, 3-class, precision, label 1
    value: 0.78
    printed: '0.78'
    quote: Precision label 1 0.33 0.50 0.81 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: high_3, metric: precision, label: 1}
  - id: high_3.precision.label2
    what: high, 3-class, precision, label 2
    value: 0.82
    printed: '0.82'
    quote: label 2 — 0.40 — — 0.82
    measure:
      op: point
      file: table3_2.json
      where: {level: high_3, metric: precision, label: 2}
  - id: high_3.precision.label0
    what: high, 3-class, precision, label 0
    value: 0.98
    printed: '0.98'
    quote: label 0 0.93 0.95 0.94 0.93 0.98
    measure:
      op: point
      file: table3_2.json
      where: {level: high_3, metric: precision, label: 0}
  - id: high_3.recall.label1
    what: high, 3-class, recall, label 1
    value: 0.88
    printed: '0.88'
    quote: Recall label 1 0.29 0.40 0.84 0.81 0.88
    measure:
      op: point
      file: table3_2.json
      where: {level: high_3, metric: recall, label: 1}
  - id: high_3.recall.label2
    what: high, 3-class, recall, label 2
    value: 0.75
    printed: '0.75'
    quote: label 2 — 0.43 — — 0.75
    measure:
      op: point
      file: table3_2.json
      where: {level: high_3, metric: recall, label: 2}
  - id: high_3.recall.label0
    what: high, 3-class, recall, label 0
    value: 0.95
    printed: '0.95'
    quote: label 0 0.94 1 0.93 0.81 0.95
    measure:
      op: point
      file: table3_2.json
      where: {level: high_3, metric: recall, label: 0}
  - id: high_3.f1.label1
    what: high, 3-class, F1, label 1
    value: 0.78
    printed: '0.78'
    quote: F1 score label 1 0.31 0.40 0.82 0.81 0.78
    measure:
      op: point
      file: table3_2.json
      where: {level: high_3, metric: f1, label: 1}
  - id: high_3.f1.label2
    what: high, 3-class, F1, label 2
    value: 0.82
    printed: '0.82'
    quote: label 2 — 0.46 — — 0.82
    measure:
      op: point
      file: table3_2.json
      where: {level: high_3, metric: f1, label: 2}
  - id: high_3.f1.label0
    what: high, 3-class, F1, label 0
    value: 0.97
    printed: '0.97'
    quote: label 0 0.93 0.98 0.93 0.93 0.97
    measure:
      op: point
      file: table3_2.json
      where: {level: high_3, metric: f1, label: 0}
- id: sec3_5_1
  chapter: ch3
  title: 'Sec 3.5.1: BP-HMM primitives per signal group'
  section: 3.5.1
  reading: the-bp-hmm---primitives-bphmm
  values:
  - id: primitives.RH
    what: right-hand primitives
    value: 55.0
    printed: '55'
    quote: 'The results highlight two sets of primitives: right hand (resulted in 55 global primitives),
      and objects (resulted in 86 global primitives).'
    measure:
      op: json
      file: summary.json
      path: [num_primitives, RH]
  - id: primitives.LH
    what: left-hand primitives
    value: 51.0
    printed: '51'
    quote: For the left hand, we obtained 51 global primitives.
    measure:
      op: json
      file: summary.json
      path: [num_primitives, LH]
  - id: primitives.Obj
    what: object (rigid-body) primitives
    value: 86.0
    printed: '86'
    quote: 'The results highlight two sets of primitives: right hand (resulted in 55 global primitives),
      and objects (resulted in 86 global primitives).'
    measure:
      op: json
      file: summary.json
      path: [num_primitives, Obj]
  - id: primitives.RH_minus_LH
    what: right-hand minus left-hand primitives (55 - 51)
    value: 4.0
    printed: '4'
    quote: We posit that the number of primitives detected for the right hand is slightly higher than
      that detected for the left hand due to the fact that most people used their right hand far more
      often than they did their left hand
    measure:
      op: json_diff
      file: summary.json
      path: [num_primitives, RH]
      minus: [num_primitives, LH]
    derived: true
- id: sec3_5_3
  chapter: ch3
  title: 'Sec 3.4.1 / 3.5.3: data set and participant classification'
  section: 3.5.3
  reading: chapter-3-motion-primitives-and-granularity-discovery
  values:
  - id: trials
    what: recorded trials (time sequences)
    value: 158.0
    printed: '158'
    quote: Out of a total of 158 time sequences, we leave out a total of 28, one per person.
    measure:
      op: json
      file: table3_2.json
      path: [config, num_trials]
  - id: held_out
    what: held-out trials, one per participant
    value: 28.0
    printed: '28'
    quote: Out of a total of 158 time sequences, we leave out a total of 28, one per person.
    measure:
      op: json
      file: table3_2.json
      path: [config, num_test]
  - id: participants.correct
    what: participants classified correctly (of 28)
    value: 21.0
    printed: '21'
    quote: The algorithm classifies 21 out of 28 participants correctly, giving us a percentage accuracy
      of 75%.
    measure:
      op: point
      file: participants.json
      where: {metric: correct}
  - id: participants.accuracy
    what: participant accuracy
    value: 0.75
    printed: 75%
    quote: The algorithm classifies 21 out of 28 participants correctly, giving us a percentage accuracy
      of 75%.
    measure:
      op: point
      file: participants.json
      where: {metric: accuracy}
- id: fig4_5
  chapter: ch4
  title: 'Fig 4.5: user 1, errors vs hidden states (Sec 4.1.5)'
  section: 4.1.5
  reading: the-readings-profiles-thesis-data-start-previous
  values:
  - id: minimum
    what: lowest mean over K and label counts
    value: 1.0
    printed: '1'
    quote: In our scenario, this trade-off results in a minimum of 1 and an average number of 2 errors
      for a task with a total of 12 steps.
    measure:
      op: min
      file: fig4_5.json
      where:
        curve: [3 labelled, 5 labelled, 10 labelled, 20 labelled]
    plot: {level: true}
  - id: average
    what: mean over every (K, label count) point
    value: 2.0
    printed: '2'
    quote: In our scenario, this trade-off results in a minimum of 1 and an average number of 2 errors
      for a task with a total of 12 steps.
    measure:
      op: pooled
      file: fig4_5.json
      where:
        curve: [3 labelled, 5 labelled, 10 labelled, 20 labelled]
    plot: {level: true}
- id: fig4_8
  chapter: ch4
  title: 'Fig 4.8: transfer to task 1 (Sec 4.1.5)'
  section: 4.1.5
  reading: the-readings-profiles-thesis-data-start-previous
  values:
  - id: transfer_min
    what: 'trained on task 0, tested on task 1: lowest mean over K'
    value: 4.0
    printed: '4'
    quote: For *task 1*, Figure 4.8 highlights that we obtain as low as 4 errors when trained entirely
      on the initial task.
    measure:
      op: min
      file: fig4_8_transfer.json
      where: {curve: 5 labelled}
    plot: {level: true}
  - id: transfer_minus_self_k16
    what: transfer minus training on task 1 itself, K = 16
    value: 1.0
    printed: '1'
    quote: For our best results, we perform worse than training on the task itself by a difference of
      only 1 error, which happens in this case for a choice of 16 hidden states for the HMM.
    measure:
      op: diff
      file: fig4_8_transfer.json
      where: {curve: 5 labelled, states: 16}
      minus_file: fig4_8_self.json
      minus_where: {curve: 5 labelled, states: 16}
- id: fig4_9
  chapter: ch4
  title: 'Fig 4.9: transfer to task 2 (Sec 4.1.5)'
  section: 4.1.5
  reading: the-readings-profiles-thesis-data-start-previous
  values:
  - id: transfer_minus_self_min
    what: lowest transfer mean minus lowest mean of training on task 2 itself
    value: 0.0
    printed: '0'
    quote: The metrics show that we perform as well as training on the task itself.
    measure:
      op: diff
      file: fig4_9_transfer.json
      where: {curve: 5 labelled}
      reduce: min
      minus_file: fig4_9_self.json
      minus_where: {curve: 5 labelled}
    derived: true
- id: fig4_12
  chapter: ch4
  title: 'Fig 4.12: SB, errors vs hidden states (Sec 4.2.3)'
  section: 4.2.3
  reading: fig-412-at-the-thesiss-operating-point-each-reading-100-runs
  values:
  - id: k128_l5
    what: K = 128, 5 labelled trajectories
    value: 0.2
    printed: '0.20'
    sd: 0.6
    sd_printed: '0.60'
    quote: Compared to choosing 256 hidden states with 10 labeled trajectories or 64 hidden states with
      3 labeled trajectories, this choice results in the lowest average number of errors (0.20) and lowest
      standard deviation (0.60).
    measure:
      op: point
      file: fig4_12.json
      where: {curve: 5 labelled, states: 128}
    plot: {x: 128, series: 5 labelled}
  - id: random_baseline
    what: 'random baseline (hrcjax: at K = 128, the same runs)'
    value: 24.68
    printed: '24.68'
    sd: 2.84
    sd_printed: '2.84'
    quote: The average for the baseline is 24.68 (s.d. 2.84).
    measure:
      op: point
      file: fig4_12.json
      where: {curve: random baseline, states: 128}
    plot: {level: true, series: random baseline}
- id: fig4_13
  chapter: ch4
  title: 'Fig 4.13: SB, SB'' and the random baseline (Sec 4.2.4)'
  section: 4.2.4
  reading: scope-what-hrcjax-does-not-reproduce-and-why
  values:
  - id: sb_robot
    what: 'SB with the robot (user study; hrcjax: simulated, K = 128, 5 labelled)'
    value: 0.46
    printed: '0.46'
    sd: 1.05
    sd_printed: '1.05'
    quote: The main set of preferences has an average of 0.46 (s.d. 1.05),
    measure:
      op: point
      file: fig4_12.json
      where: {curve: 5 labelled, states: 128}
    plot: {x: SB}
  - id: sb_prime
    what: 'participants'' own sets SB'' (user study; hrcjax: simulated, one SB'' set)'
    value: 0.61
    printed: '0.61'
    sd: 0.86
    sd_printed: '0.86'
    quote: the average for the number of errors averaged over all of the newly specified preference sets
      across all participants is 0.61 (s.d. 0.86).
    measure:
      op: point
      file: fig4_13_sbprime.json
      where: {curve: 5 labelled}
    plot: {x: SB'}
  - id: random_baseline
    what: 'random baseline (hrcjax: at K = 128)'
    value: 24.68
    printed: '24.68'
    sd: 2.84
    sd_printed: '2.84'
    quote: The average for the baseline is 24.68 (s.d. 2.84).
    measure:
      op: point
      file: fig4_12.json
      where: {curve: random baseline, states: 128}
    plot: {x: random baseline}
  not_compared:
  - {id: human, what: human-level prediction (interactive survey), value: 0.97, printed: '0.97', sd: 1.12,
    quote: The average for human-level performance is 0.97 (s.d. 1.12)., why: a user-study measurement;
      hrcjax simulates no participants}
  - {id: switches_sb, what: 'switches of the parallel order, main set (of 28 runs)', value: 11, printed: '11',
    quote: 'The data reveals that participants switched 11 out of 28 times and 10 out of 28 for the main
      and specified preference sets, respectively.', why: a user-study measurement}
  - {id: switches_sbprime, what: 'switches of the parallel order, specified sets (of 28 runs)', value: 10,
    printed: '10', quote: 'The data reveals that participants switched 11 out of 28 times and 10 out of
      28 for the main and specified preference sets, respectively.', why: a user-study measurement}
  - {id: new_sets, what: distinct newly specified preference sets, value: 7, printed: '7', quote: The
      total number of different newly specified preference sets for the last two runs with the robot amounted
      to 7 different new sets., why: a user-study measurement; hrcjax uses one SB' set}
- id: fig5_1
  chapter: ch5
  title: 'Fig 5.1: every learner, errors vs training episodes (Sec 5.6; hrcjax: the seeds protocol, mean
    over seeds)'
  section: '5.6'
  reading: errors-at-the-budgets-the-thesis-quotes
  values:
  - id: human_watch.30
    what: MAB-RL Human Watch, 30 episodes
    value: 1.13
    printed: '1.13'
    sd: 1.45
    sd_printed: '1.45'
    quote: This algorithm achieves an average number of errors of 1.13 (s.d. 1.45) and 0.53 (s.d. 0.88)
      for 30 and 40 episodes' worth of training, respectively.
    measure:
      op: point
      file: fig5_1_seeds.json
      where: {algorithm: human_watch, episodes: 30}
    plot: {x: 30, series: human_watch}
  - id: human_watch.40
    what: MAB-RL Human Watch, 40 episodes
    value: 0.53
    printed: '0.53'
    sd: 0.88
    sd_printed: '0.88'
    quote: This algorithm achieves an average number of errors of 1.13 (s.d. 1.45) and 0.53 (s.d. 0.88)
      for 30 and 40 episodes' worth of training, respectively.
    measure:
      op: point
      file: fig5_1_seeds.json
      where: {algorithm: human_watch, episodes: 40}
    plot: {x: 40, series: human_watch}
  - id: human_watch.200
    what: MAB-RL Human Watch, 200 episodes
    value: 0.0
    printed: '0'
    quote: Once we reach 200 episodes for the training phase, our error is consistently 0.
    measure:
      op: point
      file: fig5_1_seeds.json
      where: {algorithm: human_watch, episodes: 200}
    plot: {x: 200, series: human_watch}
  not_compared:
  - {id: human_level, what: 'human-level prediction (Sec 4.2), drawn as the dashed level', value: 0.97,
    printed: '0.97', sd: 1.12, quote: 'This is on par with the human-level performance reported in Section
      4.2, with an average of 0.97 (s.d. 1.12) for the same supportive behavior preference set.', why: a
      user-study measurement}
- id: fig5_2
  chapter: ch5
  title: 'Fig 5.2: the MAB-RL learners and HMAB-RL (Sec 5.6; hrcjax: the seeds protocol, mean over seeds)'
  section: '5.6'
  reading: errors-at-the-budgets-the-thesis-quotes
  values:
  - id: human_watch.40
    what: MAB-RL Human Watch, 40 episodes
    value: 0.53
    printed: '0.53'
    sd: 0.88
    sd_printed: '0.88'
    quote: 'The curves suggest that the algorithms perform, from best to worst, in the following order:
      *MAB-RL Human Watch* (average 0.53, s.d. 0.88 for training 40 episodes), *HMAB-RL Human Watch* (average
      1.27, s.d. 1.69 for training 40 episodes), *MAB-RL Robot Watch* (average 1.53, s.d. 1.02 for training
      40 episodes), and *MAB-RL Robot Communicative Actions* (average 2.87, s.d. 1.41 for training 40
      episodes).'
    measure:
      op: point
      file: fig5_2_seeds.json
      where: {algorithm: human_watch, episodes: 40}
    plot: {x: 40, series: human_watch}
  - id: hmab.40
    what: HMAB-RL Human Watch, 40 episodes
    value: 1.27
    printed: '1.27'
    sd: 1.69
    sd_printed: '1.69'
    quote: 'The curves suggest that the algorithms perform, from best to worst, in the following order:
      *MAB-RL Human Watch* (average 0.53, s.d. 0.88 for training 40 episodes), *HMAB-RL Human Watch* (average
      1.27, s.d. 1.69 for training 40 episodes), *MAB-RL Robot Watch* (average 1.53, s.d. 1.02 for training
      40 episodes), and *MAB-RL Robot Communicative Actions* (average 2.87, s.d. 1.41 for training 40
      episodes).'
    measure:
      op: point
      file: fig5_2_seeds.json
      where: {algorithm: hmab, episodes: 40}
    plot: {x: 40, series: hmab}
  - id: robot_watch.40
    what: MAB-RL Robot Watch, 40 episodes
    value: 1.53
    printed: '1.53'
    sd: 1.02
    sd_printed: '1.02'
    quote: 'The curves suggest that the algorithms perform, from best to worst, in the following order:
      *MAB-RL Human Watch* (average 0.53, s.d. 0.88 for training 40 episodes), *HMAB-RL Human Watch* (average
      1.27, s.d. 1.69 for training 40 episodes), *MAB-RL Robot Watch* (average 1.53, s.d. 1.02 for training
      40 episodes), and *MAB-RL Robot Communicative Actions* (average 2.87, s.d. 1.41 for training 40
      episodes).'
    measure:
      op: point
      file: fig5_2_seeds.json
      where: {algorithm: robot_watch, episodes: 40}
    plot: {x: 40, series: robot_watch}
  - id: communicative.40
    what: MAB-RL Robot Communicative Actions, 40 episodes
    value: 2.87
    printed: '2.87'
    sd: 1.41
    sd_printed: '1.41'
    quote: 'The curves suggest that the algorithms perform, from best to worst, in the following order:
      *MAB-RL Human Watch* (average 0.53, s.d. 0.88 for training 40 episodes), *HMAB-RL Human Watch* (average
      1.27, s.d. 1.69 for training 40 episodes), *MAB-RL Robot Watch* (average 1.53, s.d. 1.02 for training
      40 episodes), and *MAB-RL Robot Communicative Actions* (average 2.87, s.d. 1.41 for training 40
      episodes).'
    measure:
      op: point
      file: fig5_2_seeds.json
      where: {algorithm: communicative, episodes: 40}
    plot: {x: 40, series: communicative}
  - id: human_watch.human_level_at
    what: 'MAB-RL Human Watch: first budget with mean errors at or below the human level 0.97'
    value: 40.0
    printed: '40'
    quote: The algorithms reach performance on par human human-level performance at 40, 100, 100, and
      500, respectively.
    measure:
      op: first_at_or_below
      file: fig5_2_seeds.json
      where: {algorithm: human_watch}
      level: 0.97
      x: episodes
  - id: hmab.human_level_at
    what: 'HMAB-RL Human Watch: first budget with mean errors at or below the human level 0.97'
    value: 100.0
    printed: '100'
    quote: The algorithms reach performance on par human human-level performance at 40, 100, 100, and
      500, respectively.
    measure:
      op: first_at_or_below
      file: fig5_2_seeds.json
      where: {algorithm: hmab}
      level: 0.97
      x: episodes
  - id: robot_watch.human_level_at
    what: 'MAB-RL Robot Watch: first budget with mean errors at or below the human level 0.97'
    value: 100.0
    printed: '100'
    quote: The algorithms reach performance on par human human-level performance at 40, 100, 100, and
      500, respectively.
    measure:
      op: first_at_or_below
      file: fig5_2_seeds.json
      where: {algorithm: robot_watch}
      level: 0.97
      x: episodes
  - id: communicative.human_level_at
    what: 'MAB-RL Robot Communicative Actions: first budget with mean errors at or below the human level
      0.97'
    value: 500.0
    printed: '500'
    quote: The algorithms reach performance on par human human-level performance at 40, 100, 100, and
      500, respectively.
    measure:
      op: first_at_or_below
      file: fig5_2_seeds.json
      where: {algorithm: communicative}
      level: 0.97
      x: episodes
- id: fig5_3
  chapter: ch5
  title: 'Fig 5.3: single agent with and without the ordering preference (Sec 5.6; hrcjax: the seeds protocol,
    mean over seeds)'
  section: '5.6'
  reading: errors-at-the-budgets-the-thesis-quotes
  values:
  - id: single.40
    what: Single-agent Q-learning, 40 episodes
    value: 1.07
    printed: '1.07'
    sd: 1.57
    sd_printed: '1.57'
    quote: The Single-Agent RL with no preferences executes on par with human-level performance at 40
      episodes, with an average of 1.07, s.d. 1.57, and the Single-Agent RL with Ordering Preferences
      does so at 40 episodes, with an average of 0.6, s.d. 1.20.
    measure:
      op: point
      file: fig5_3_seeds.json
      where: {algorithm: single, episodes: 40}
    plot: {x: 40, series: single}
  - id: single_pref.40
    what: Single-agent Q-learning with ordering preferences, 40 episodes
    value: 0.6
    printed: '0.6'
    sd: 1.2
    sd_printed: '1.20'
    quote: The Single-Agent RL with no preferences executes on par with human-level performance at 40
      episodes, with an average of 1.07, s.d. 1.57, and the Single-Agent RL with Ordering Preferences
      does so at 40 episodes, with an average of 0.6, s.d. 1.20.
    measure:
      op: point
      file: fig5_3_seeds.json
      where: {algorithm: single_pref, episodes: 40}
    plot: {x: 40, series: single_pref}
  - id: single.human_level_at
    what: 'Single-agent Q-learning: first budget with mean errors at or below the human level 0.97'
    value: 40.0
    printed: '40'
    quote: The Single-Agent RL with no preferences executes on par with human-level performance at 40
      episodes, with an average of 1.07, s.d. 1.57, and the Single-Agent RL with Ordering Preferences
      does so at 40 episodes, with an average of 0.6, s.d. 1.20.
    measure:
      op: first_at_or_below
      file: fig5_3_seeds.json
      where: {algorithm: single}
      level: 0.97
      x: episodes
  - id: single_pref.human_level_at
    what: 'Single-agent Q-learning with ordering preferences: first budget with mean errors at or below
      the human level 0.97'
    value: 40.0
    printed: '40'
    quote: The Single-Agent RL with no preferences executes on par with human-level performance at 40
      episodes, with an average of 1.07, s.d. 1.57, and the Single-Agent RL with Ordering Preferences
      does so at 40 episodes, with an average of 0.6, s.d. 1.20.
    measure:
      op: first_at_or_below
      file: fig5_3_seeds.json
      where: {algorithm: single_pref}
      level: 0.97
      x: episodes
- id: fig5_4
  chapter: ch5
  title: 'Fig 5.4: MAB-RL against HMAB-RL Human Watch (Sec 5.6; hrcjax: the seeds protocol, mean over
    seeds)'
  section: '5.6'
  reading: errors-at-the-budgets-the-thesis-quotes
  values:
  - id: human_watch.40
    what: MAB-RL Human Watch, 40 episodes
    value: 0.53
    printed: '0.53'
    sd: 0.88
    sd_printed: '0.88'
    quote: 'As the figure highlights, the *MAB-RL Human Watch* algorithm performs on par with human-level
      performance with an average of 0.53, Figure 5.4: Comparison between the *MAB-RL* Human Watch and
      the *HMAB-RL* Human Watch algorithms. This graph shows the average number of errors per length of
      training sessions. The top graph shows the length of the training sessions in terms of the total
      number of episodes, while the bottom graph shows the length in terms of the averaged number of states
      visited (it takes into account the length of each episode). Each session was ran three different
      times and the results were averaged. The error bars represent standard deviation. s.d. 0.88 when
      trained for 40 episodes, resulting in an average of 974.33 states visited throughout the 40 episodes.
      However, the *HMAB-RL Human Watch* algorithm does so with an average of 1.07, s.d. 1.39 when trained
      for 50 episodes, but resulting in an average of only 776.00 states visited throughout the 50 episodes.'
    measure:
      op: point
      file: fig5_4_seeds.json
      where: {algorithm: human_watch, episodes: 40}
    plot: {x: 40, series: human_watch}
  - id: hmab.50
    what: HMAB-RL Human Watch, 50 episodes
    value: 1.07
    printed: '1.07'
    sd: 1.39
    sd_printed: '1.39'
    quote: 'As the figure highlights, the *MAB-RL Human Watch* algorithm performs on par with human-level
      performance with an average of 0.53, Figure 5.4: Comparison between the *MAB-RL* Human Watch and
      the *HMAB-RL* Human Watch algorithms. This graph shows the average number of errors per length of
      training sessions. The top graph shows the length of the training sessions in terms of the total
      number of episodes, while the bottom graph shows the length in terms of the averaged number of states
      visited (it takes into account the length of each episode). Each session was ran three different
      times and the results were averaged. The error bars represent standard deviation. s.d. 0.88 when
      trained for 40 episodes, resulting in an average of 974.33 states visited throughout the 40 episodes.
      However, the *HMAB-RL Human Watch* algorithm does so with an average of 1.07, s.d. 1.39 when trained
      for 50 episodes, but resulting in an average of only 776.00 states visited throughout the 50 episodes.'
    measure:
      op: point
      file: fig5_4_seeds.json
      where: {algorithm: hmab, episodes: 50}
    plot: {x: 50, series: hmab}
  - id: hmab.human_level_at_fig5_4
    what: 'HMAB-RL Human Watch: first budget at or below the human level 0.97 (Fig 5.4''s reading: 50
      episodes; Fig 5.2''s: 100)'
    value: 50.0
    printed: '50'
    quote: 'As the figure highlights, the *MAB-RL Human Watch* algorithm performs on par with human-level
      performance with an average of 0.53, Figure 5.4: Comparison between the *MAB-RL* Human Watch and
      the *HMAB-RL* Human Watch algorithms. This graph shows the average number of errors per length of
      training sessions. The top graph shows the length of the training sessions in terms of the total
      number of episodes, while the bottom graph shows the length in terms of the averaged number of states
      visited (it takes into account the length of each episode). Each session was ran three different
      times and the results were averaged. The error bars represent standard deviation. s.d. 0.88 when
      trained for 40 episodes, resulting in an average of 974.33 states visited throughout the 40 episodes.
      However, the *HMAB-RL Human Watch* algorithm does so with an average of 1.07, s.d. 1.39 when trained
      for 50 episodes, but resulting in an average of only 776.00 states visited throughout the 50 episodes.'
    measure:
      op: first_at_or_below
      file: fig5_4_seeds.json
      where: {algorithm: hmab}
      level: 0.97
      x: episodes
  - id: human_watch.states_40
    what: 'MAB-RL Human Watch: states visited in 40 episodes (hrcjax: decision epochs)'
    value: 974.33
    printed: '974.33'
    quote: 'As the figure highlights, the *MAB-RL Human Watch* algorithm performs on par with human-level
      performance with an average of 0.53, Figure 5.4: Comparison between the *MAB-RL* Human Watch and
      the *HMAB-RL* Human Watch algorithms. This graph shows the average number of errors per length of
      training sessions. The top graph shows the length of the training sessions in terms of the total
      number of episodes, while the bottom graph shows the length in terms of the averaged number of states
      visited (it takes into account the length of each episode). Each session was ran three different
      times and the results were averaged. The error bars represent standard deviation. s.d. 0.88 when
      trained for 40 episodes, resulting in an average of 974.33 states visited throughout the 40 episodes.
      However, the *HMAB-RL Human Watch* algorithm does so with an average of 1.07, s.d. 1.39 when trained
      for 50 episodes, but resulting in an average of only 776.00 states visited throughout the 50 episodes.'
    measure:
      op: point
      file: states_visited.json
      where: {algorithm: human_watch, episodes: 40}
    plot: {x: 974.33, y: 0.53, series: human_watch, states_visited: true}
  - id: hmab.states_50
    what: 'HMAB-RL Human Watch: states visited in 50 episodes (hrcjax: decision epochs)'
    value: 776.0
    printed: '776.00'
    quote: 'As the figure highlights, the *MAB-RL Human Watch* algorithm performs on par with human-level
      performance with an average of 0.53, Figure 5.4: Comparison between the *MAB-RL* Human Watch and
      the *HMAB-RL* Human Watch algorithms. This graph shows the average number of errors per length of
      training sessions. The top graph shows the length of the training sessions in terms of the total
      number of episodes, while the bottom graph shows the length in terms of the averaged number of states
      visited (it takes into account the length of each episode). Each session was ran three different
      times and the results were averaged. The error bars represent standard deviation. s.d. 0.88 when
      trained for 40 episodes, resulting in an average of 974.33 states visited throughout the 40 episodes.
      However, the *HMAB-RL Human Watch* algorithm does so with an average of 1.07, s.d. 1.39 when trained
      for 50 episodes, but resulting in an average of only 776.00 states visited throughout the 50 episodes.'
    measure:
      op: point
      file: states_visited.json
      where: {algorithm: hmab, episodes: 50}
    plot: {x: 776.0, y: 1.07, series: hmab, states_visited: true}
- id: secA_5
  chapter: appA
  title: 'Sec A.5: the simulated agent pool'
  section: A.5
  reading: appendix-a-skill-durations
  values:
  - id: agents
    what: simulated agents per pool
    value: 20.0
    printed: '20'
    quote: Our dataset included 20 simulated agents performing 25 demonstrations of each piece of furniture.
    measure:
      op: json
      file: appa_results.json
      path: [config, n_agents]
  - id: demos
    what: demonstrations of each task per agent
    value: 25.0
    printed: '25'
    quote: Our dataset included 20 simulated agents performing 25 demonstrations of each piece of furniture.
    measure:
      op: json
      file: appa_results.json
      path: [config, n_demos]
  - id: tasks_x_demos
    what: demonstrations per agent, all tasks (3 tasks x 25)
    value: 75.0
    printed: '75'
    quote: This resulted in 75 total trials per agent and a total of 1500 demonstrations.
    measure:
      op: json_product
      file: appa_results.json
      path: [config, n_demos]
      times_len: [config, tasks]
- id: figA_3a
  chapter: appA
  title: 'Fig A.3a: cross-task transfer (Sec A.5.1)'
  section: A.5.1
  reading: appendix-a-skill-durations
  values:
  - id: cross_task.no_transfer
    what: 'no transfer, fully trained (hrcjax: last training amount; mean over pools)'
    value: 0.638
    printed: '0.638'
    sd: 0.136
    sd_printed: '0.136'
    quote: Using solely the generic heuristic prior for each skill in the target task results in a substantial
      performance estimation error for our generated agent pool ($M = 0.638, \sigma = 0.136$).
    measure: {op: appa, file: appa_results.json, block: cross_task, group: conditions, name: no transfer}
    plot: {last: true, series: no transfer}
  - id: cross_task.single_task
    what: 'single task, fully trained (hrcjax: last training amount; mean over pools)'
    value: 0.368
    printed: '.368'
    sd: 0.06
    sd_printed: '0.06'
    quote: When trained with one other task, the prediction error reduces by over a third ($M = .368,
      \sigma = 0.06$).
    measure: {op: appa, file: appa_results.json, block: cross_task, group: conditions, name: single task}
    plot: {last: true, series: single task}
  - id: cross_task.all_other_tasks
    what: 'all other tasks, fully trained (hrcjax: last training amount; mean over pools)'
    value: 0.236
    printed: '0.236'
    sd: 0.024
    sd_printed: '0.024'
    quote: Providing training data on a second task further improves prediction results, resulting in
      a 24% error when fully trained ($M = 0.236, \sigma = 0.024$).
    measure: {op: appa, file: appa_results.json, block: cross_task, group: conditions, name: all other
        tasks}
    plot: {last: true, series: all other tasks}
- id: figA_3b
  chapter: appA
  title: 'Fig A.3b: extrapolation, converged errors (Sec A.5.2)'
  section: A.5.2
  reading: appendix-a-skill-durations
  values:
  - id: extrapolation.no_transfer
    what: 'no transfer, fully trained (hrcjax: last training amount; mean over pools)'
    value: 0.2
    printed: 20%
    quote: Within-agent, cross-task methods do considerably better, with the proficiency modeling and
      no-transfer methods converging to approximately 20% error.
    measure: {op: appa, file: appa_results.json, block: extrapolation, group: methods, name: no transfer}
    plot: {last: true, series: no transfer}
  - id: extrapolation.naive_transfer
    what: 'naive transfer, fully trained (hrcjax: last training amount; mean over pools)'
    value: 0.41
    printed: 41%
    quote: with naive transfer and experience curve strategies peaking at approximately 41% error.
    measure: {op: appa, file: appa_results.json, block: extrapolation, group: methods, name: naive transfer}
    plot: {last: true, series: naive transfer}
  - id: extrapolation.experience_curve
    what: 'experience curve, fully trained (hrcjax: last training amount; mean over pools)'
    value: 0.41
    printed: 41%
    quote: with naive transfer and experience curve strategies peaking at approximately 41% error.
    measure: {op: appa, file: appa_results.json, block: extrapolation, group: methods, name: experience
        curve}
    plot: {last: true, series: experience curve}
  - id: extrapolation.proficiency
    what: 'proficiency, fully trained (hrcjax: last training amount; mean over pools)'
    value: 0.2
    printed: 20%
    quote: Within-agent, cross-task methods do considerably better, with the proficiency modeling and
      no-transfer methods converging to approximately 20% error.
    measure: {op: appa, file: appa_results.json, block: extrapolation, group: methods, name: proficiency}
    plot: {last: true, series: proficiency}
  - id: extrapolation.full_model
    what: 'full model, fully trained (hrcjax: last training amount; mean over pools)'
    value: 0.13
    printed: 13%
    quote: Our full model, combining developmentally inspired aspects of cross- and within-agent knowledge
      transfer, performs noticeably better, rapidly converging to approximately 13% error.
    measure: {op: appa, file: appa_results.json, block: extrapolation, group: methods, name: full model}
    plot: {last: true, series: full model}

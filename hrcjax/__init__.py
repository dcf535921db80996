"""hrcjax: learning supportive robot behaviours for human-robot collaboration, in pure JAX.

Modules:
    htm           hierarchical task models: validation, counting, enumeration, sampling
    tasks         the thesis's built-in chair tasks, behaviour sets and preference sets
    behaviours    preference sets (data plus position rules) and label matrices
    observations  noisy-signature and object-presence observation generators
    data          one-call dataset builder (trajectories, observations, labels, mask)
    hmm           Bernoulli HMM engine on an emission-agnostic core (Ch 4)
    preferences   the personalised supportive-behaviour model (Eqs 4.1, 4.4)
    decisions     decision rules, strict / parallel-tolerant errors, random baseline
    rl            HTM environment and model-free learners (Ch 5)
    mocap, gaussian_hmm, granularity, dtw, knn, metrics
                  motion primitives and granularity discovery (Ch 3)
    skills        skill-duration prediction (Appendix A)
    sharding      runs sharded across devices
    results       result files with provenance, progress lines
    experiments   the named reproductions behind ``hrcjax reproduce``
    cli           the ``hrcjax`` command line
"""

__version__ = "0.1.0"

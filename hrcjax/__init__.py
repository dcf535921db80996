"""hrcjax: learning supportive robot behaviours for human-robot collaboration, in pure JAX.

Subpackages, one idea each (thesis sections in their docstrings)::

    tasks         hierarchical task models, the built-in chairs, preference sets, observations,
                  datasets (Secs 4.1-4.2, Ch 5)
    hmm           HMM layer: emission-agnostic core, Bernoulli (Ch 4) and Gaussian (Ch 3) models
    support       the supportive-behaviour model (Eqs 4.1-4.4), decision rules, error counts,
                  random baseline, calibrated reference (Ch 4)
    rl            HTM environment and model-free learners (Ch 5)
    primitives    motion-capture simulator, DTW, k-NN, metrics, granularity discovery (Ch 3)
    skills        skill-duration prediction (Appendix A)
    experiments   the shared runner, result files and the four reproductions

Modules::

    tracing       concrete-or-traced test behind every host-side input check
    sharding      runs sharded across devices (used by support sweeps and rl)
    compile_options  XLA compile options of programs that run briefly (quick runs, small sweeps)
    cli           the ``hrcjax`` command line
"""

__version__ = "0.1.0"

"""hrcjax: learning supportive robot behaviours for human-robot collaboration, in pure JAX.

Modules:
    htm       hierarchical task models (trees of subtasks), counting, enumeration, sampling
    tasks     the thesis's built-in chair tasks, behaviour sets and preference sets
    data      observation (signature / object-presence) and label generators
    cli       the ``hrcjax`` command line
"""

__version__ = "0.1.0"

"""``python -m hrcjax.cli``: the ``hrcjax`` command."""

import sys

from hrcjax.cli import main

sys.exit(main())

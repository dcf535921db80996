"""Test-session settings: the suite is hermetic, so ``hrcjax`` commands run in-process by the
tests do not switch on the persistent XLA cache in the user's home (``HRCJAX_CACHE=off``)."""

import os

os.environ["HRCJAX_CACHE"] = "off"

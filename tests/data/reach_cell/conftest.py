"""Collect this distribution's tests only where it is installed.

The main suite's ``testpaths`` holds this folder, but ``manipipe_reach_cell`` is importable only
once the distribution is installed (``tests/test_third_task.py`` installs it into a temporary
target and runs these tests there in a subprocess).
"""

import importlib.util

collect_ignore_glob = [] if importlib.util.find_spec("manipipe_reach_cell") else ["tests/*"]

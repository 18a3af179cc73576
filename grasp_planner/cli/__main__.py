"""``python -m grasp_planner.cli``: the same as ``plan-grasp``."""

import sys

from grasp_planner.cli.command import main

sys.exit(main())

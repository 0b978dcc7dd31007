"""``python -m drake_grasp``: the ``drake-grasp`` command line."""

import sys

from drake_grasp.cli import main

sys.exit(main())

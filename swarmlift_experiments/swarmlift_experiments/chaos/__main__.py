"""Run the chaos command: ``python -m swarmlift_experiments.chaos``."""

import sys

from swarmlift_experiments.chaos.cli import main

sys.exit(main())

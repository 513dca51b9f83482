"""Run the campaign command: ``python -m swarmlift_experiments.campaign``."""

import sys

from swarmlift_experiments.campaign.cli import main

sys.exit(main())

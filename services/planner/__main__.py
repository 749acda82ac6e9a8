"""``python -m tandem.planner``: the same as ``tandem run planner``."""

import sys

from tandem.planner.service import PlannerService
from tandem.service import run_service

sys.exit(run_service(PlannerService))

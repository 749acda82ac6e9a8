"""``python -m tandem.sim``: the same as ``tandem run sim``."""

import sys

from tandem.service import run_service
from tandem.sim.service import SimService

sys.exit(run_service(SimService))

"""``python -m tandem.human``: the same as ``tandem run human``."""

import sys

from tandem.human.service import HumanService
from tandem.service import run_service

sys.exit(run_service(HumanService))

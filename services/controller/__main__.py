"""``python -m tandem.controller``: the same as ``tandem run controller``."""

import sys

from tandem.controller.service import ControllerService
from tandem.service import run_service

sys.exit(run_service(ControllerService))

"""``python -m tandem.har``: the same as ``tandem run har``."""

import sys

from tandem.har.service import HarService
from tandem.service import run_service

sys.exit(run_service(HarService))

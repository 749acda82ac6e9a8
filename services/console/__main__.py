"""``python -m tandem.console``: the same as ``tandem run console``."""

import sys

from tandem.console.service import ConsoleService
from tandem.service import run_service

sys.exit(run_service(ConsoleService))

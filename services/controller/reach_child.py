"""``python -m tandem.controller.reach_child``: the child process of
:class:`~tandem.controller.reach_worker.ProcessReach` (its own module, so that the messages
it pickles are those of :mod:`tandem.controller.reach_worker`)."""

import sys

from tandem.controller.reach_worker import main

if __name__ == "__main__":
    main(sys.argv[1:])

"""Tandem: adaptive human-robot cooperation for assembly-like tasks.

The package ``tandem`` is the shared spine (bus, message contracts, configuration,
launcher, command line); each service lives in ``tandem.<service>``.
"""

__version__ = "0.1.0"

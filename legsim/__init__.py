"""legsim: designing and stress-testing walking controllers on Drake.

The thin front of the project: the command line (``legsim``, ``legsim.cli``). The pipeline itself is in
``pipeline`` (stages, store, orchestration), the robots in ``plants`` and the published studies in
``studies``.
"""

from importlib import metadata

try:
    __version__ = metadata.version("legsim")
except metadata.PackageNotFoundError:  # run from a checkout that is not installed
    __version__ = "unknown"

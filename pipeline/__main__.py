"""``python -m pipeline``: the command line, as ``legsim``."""

from legsim.cli import main

main()

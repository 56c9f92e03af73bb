"""``python -m legsim``: the command line."""

from legsim.cli import main

main()

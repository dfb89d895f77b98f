"""`python -m certexplain COMMAND ...`: the same command line as `certexplain COMMAND ...`."""
import sys

from .cli import entry

sys.exit(entry())

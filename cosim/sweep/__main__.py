"""``python -m cosim.sweep``: see cosim.sweep.cli."""
from .cli import cli

cli()

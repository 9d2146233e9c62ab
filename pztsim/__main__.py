"""``python -m pztsim``: the ``pztsim`` command (pztsim/cli.py)."""

from .cli import entry

if __name__ == "__main__":
    entry()

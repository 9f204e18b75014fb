"""Entry point of the ``seairl`` command (``python -m seairl.cli``, the console script): the command
line itself is :mod:`seairl.run.cli`."""
from seairl.run.cli import main

if __name__ == "__main__":
    main()

"""``python -m skysense``: the same as the ``skysense`` command."""

import sys

from skysense.cli import main

if __name__ == "__main__":
    sys.exit(main())

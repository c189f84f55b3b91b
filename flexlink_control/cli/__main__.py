"""``python -m flexlink_control.cli``: the flexlink command."""

import sys

from flexlink_control.cli import main

if __name__ == "__main__":
    sys.exit(main())

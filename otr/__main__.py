"""`python -m otr ...`."""

import sys

from otr.cli import main

if __name__ == "__main__":
    sys.exit(main())

"""`python -m iql ...`"""

import sys

from iql.cli import main

sys.exit(main())

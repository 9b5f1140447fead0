"""``python -m dyngrasp``: the command line."""

import sys

from dyngrasp.cli import main

sys.exit(main())

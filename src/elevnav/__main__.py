"""`python -m elevnav` runs the command line."""

import sys

from elevnav.cli import main

sys.exit(main())

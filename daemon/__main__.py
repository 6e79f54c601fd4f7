"""`python -m gaitwatch.daemon` runs the command line."""

import sys

from gaitwatch.daemon.cli import main

sys.exit(main())

"""``python -m optdesign`` runs the command-line interface."""

import sys

from optdesign.cli import main

sys.exit(main())

"""``python -m toughcal`` runs the command line."""

import sys

from toughcal.cli import main

sys.exit(main())

"""``python -m auvtrack``: the command line."""

import sys

from auvtrack.cli.main import main

sys.exit(main())

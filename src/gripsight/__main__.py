"""``python -m gripsight``."""

import sys

from gripsight.cli.main import main

sys.exit(main())

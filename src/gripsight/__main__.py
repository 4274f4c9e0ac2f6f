"""``python -m gripsight``."""

import sys

try:
    from gripsight.cli.main import main
except KeyboardInterrupt:  # Ctrl-C while the command is still starting
    print("gripsight: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())

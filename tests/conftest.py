"""Settings every test shares."""

from __future__ import annotations

import signal

# A test runner started in the background of a non-interactive shell inherits SIGINT as
# ignored, and so would every command a test starts: Python then installs no Ctrl-C
# handler and the tests that press Ctrl-C (os.killpg(..., SIGINT)) see nothing happen.
# Restoring Python's handler here gives the commands the default disposition again
# (an exec resets handled signals, not ignored ones), as a terminal would.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

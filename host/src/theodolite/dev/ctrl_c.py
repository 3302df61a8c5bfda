"""Children that take Ctrl-C as a terminal's foreground job does, however the parent started.

A job that a non-interactive shell starts in the background (`cmd &`, nohup, some CI runners)
inherits SIGINT ignored, and so does everything it runs: Python then installs no
KeyboardInterrupt handler, and a test's SIGINT does nothing. Passing `preexec_fn=default_sigint`
to Popen gives the child the default disposition a terminal's foreground job has.
"""

from __future__ import annotations

import signal


def default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)

"""``python -m teleobs`` and the ``teleobs`` console script.

The signal handlers go in before anything heavy is imported, so that a Ctrl-C or SIGTERM
while numpy, numba and Pinocchio load also ends with exit code 130 and one line. (The Python
interpreter's own start-up, before this module runs, keeps the default behaviour.)
"""

import os
import sys


def main() -> int:
    """Install the signal handlers, then run `teleobs.cli.main`."""
    from . import _signals

    _signals.install()  # for the life of the process: no gap before cli.main's own
    try:
        from .cli import main as cli_main

        code = cli_main()
    except KeyboardInterrupt:
        print("teleobs: interrupted; nothing was written", file=sys.stderr)
        code = 130
    if code == 130:
        _exit_now(code)
    return code


def _exit_now(code: int) -> None:
    """Leave with ``code`` at once, everything already cleaned up. An interruption that landed
    inside an ``exec`` of a string (dataclasses and namedtuple make their methods so) leaves
    CPython's "unhandled KeyboardInterrupt" flag set even though it was handled, and the
    interpreter would then end by SIGINT (exit −2) instead of with 130."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())

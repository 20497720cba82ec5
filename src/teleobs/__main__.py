"""``python -m teleobs`` and the ``teleobs`` console script.

The signal handlers go in before anything heavy is imported, so that a Ctrl-C or SIGTERM
while numpy, numba and Pinocchio load also ends with exit code 130 and one line. (The Python
interpreter's own start-up, before this module runs, keeps the default behaviour.)
"""

import atexit
import os
import signal
import sys

_HELD = (signal.SIGINT, signal.SIGTERM)
_exiting = {"now": False}


def main() -> int:
    """Install the signal handlers, then run `teleobs.cli.main`."""
    from . import _signals

    _signals.install()  # for the life of the process: no gap before cli.main's own
    atexit.register(_exit_if_signalled)  # the first registered: it runs last
    try:
        from .cli import main as cli_main

        code = cli_main()
        _hold_signals()
    except BaseException as exc:
        if not _interruption(exc):
            raise
        print("teleobs: interrupted; nothing was written", file=sys.stderr)
        code = 130
    if code == 130:
        _exit_now(code)
    return code


def _hold_signals() -> None:
    """The command has finished: from here on, a signal ends the process with 130 at the end
    of its exit (`_exit_if_signalled`), not by the signal (exit −2, −15)."""
    _exiting["now"] = True


def _exit_if_signalled() -> None:
    """The last atexit handler: signals are ignored for the rest of the exit (the default
    handlers Python puts back would end it by the signal), and one that arrived during the
    exit (the handler's flag) ends the process with 130, as an interruption does elsewhere."""
    if not _exiting["now"]:
        return
    for s in _HELD:
        signal.signal(s, signal.SIG_IGN)
    from . import _signals

    try:
        _signals.check()
    except KeyboardInterrupt:
        print("teleobs: interrupted while exiting; the command had finished", file=sys.stderr)
        _exit_now(130)


def _interruption(exc: BaseException) -> bool:
    """Whether ``exc`` is the interruption, or an error it caused: a signal that lands while a
    class is being made at import (``dataclasses`` calls ``__set_name__``) reaches here as the
    ``RuntimeError`` Python wraps it in."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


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

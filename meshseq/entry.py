"""The ``meshseq`` console script (``python -m meshseq`` too): the command line, with
SIGTERM and SIGHUP turned into ``Terminated`` (a ``KeyboardInterrupt``, so every
cleanup that Ctrl-C runs also runs for them) from the first instant, and an interrupt
during start-up (the imports take a moment) reported as one line like any other."""

from __future__ import annotations

import signal
import sys
import threading


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM or SIGHUP."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _raise(signum: int, _frame) -> None:
    raise Terminated(signum)


def raise_on_signals() -> None:
    """SIGTERM and SIGHUP raise ``Terminated`` in the main thread (nothing when called
    from another thread, where handlers cannot be set)."""
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(signum, _raise)


def interrupted(exc: KeyboardInterrupt) -> int:
    """Report an interrupt or a termination in one line; the exit status (128 + signal)."""
    signum = exc.signum if isinstance(exc, Terminated) else signal.SIGINT
    name = signal.Signals(signum).name
    sys.stderr.write(f"meshseq: error: {'interrupted' if name == 'SIGINT' else 'terminated'} ({name}); "
                     f"no output written\n")
    return 128 + signum


def main() -> int:
    """Run the command line on ``sys.argv[1:]``; the exit status."""
    try:
        raise_on_signals()
        from .cli import main as cli_main
    except KeyboardInterrupt as exc:
        return interrupted(exc)
    return cli_main()

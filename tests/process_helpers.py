"""Helpers for tests that drive real processes with signals."""

import signal


def default_sigint() -> None:
    """``preexec_fn`` for test subprocesses that must see Ctrl-C: a shell that starts the test
    run in the background (``cmd &``, as CI scripts and nohup do) leaves SIGINT ignored, and a
    Python child would inherit that and never raise KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)

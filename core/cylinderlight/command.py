"""The `cylinderlight` command (pyproject's entry point): ``cli.main``, where Ctrl-C while the
engine's modules load (numpy, the C library's binding: a tenth of a second) ends as it does at any
other moment, ``cylinderlight: cancelled`` and status 130. Raised there, KeyboardInterrupt gave a
traceback, or inside numpy's own initialisation an ImportError, so during the imports Ctrl-C is
only noted."""
import signal
import sys


def main():
    interrupted = []
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.default_int_handler:
        signal.signal(signal.SIGINT, lambda signum, frame: interrupted.append(signum))
    try:
        from .cli import main as run
    finally:
        signal.signal(signal.SIGINT, previous)
    if interrupted:
        print("cylinderlight: cancelled", file=sys.stderr)
        return 130
    return run()

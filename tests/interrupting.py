"""Ctrl-C in a child process: run a script that prints "ready" before its long call, send it
SIGINT a second later, and report what it printed after and how long it took to stop."""

import signal
import subprocess
import sys
import textwrap
import time


def interrupt_after_ready(
    script: str, wait: float = 1.0, timeout: float = 60.0, until: str | None = None
) -> tuple[list[str], float]:
    """The words the child printed after "ready", and the seconds from SIGINT to its exit. The
    script should restore Python's SIGINT handler first (a shell's background jobs start with
    SIGINT ignored). With `until`, the seconds are to the line `until` instead (for work that
    goes on in the background once the call has returned, and delays the exit)."""
    with subprocess.Popen([sys.executable, "-c", textwrap.dedent(script)], stdout=subprocess.PIPE, text=True) as proc:
        try:
            assert proc.stdout.readline().strip() == "ready"
            time.sleep(wait)  # into the long call
            assert proc.poll() is None, "the call ended before the signal"
            start = time.perf_counter()
            proc.send_signal(signal.SIGINT)
            if until is None:
                out, _ = proc.communicate(timeout=timeout)
                return out.split(), time.perf_counter() - start
            first = proc.stdout.readline()
            elapsed = time.perf_counter() - start
            # the rest through the same buffered reader (communicate() with a timeout reads
            # the pipe itself, past what readline() buffered); pytest-timeout bounds a hang
            rest = proc.stdout.read()
            proc.wait(timeout=timeout)
            assert first.strip() == until, f"printed {first!r} before {until!r}"
            return (first + rest).split(), elapsed
        finally:
            proc.kill()

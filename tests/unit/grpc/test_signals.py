"""StopSignals sees a signal whichever thread the kernel runs its handler on.

Each case runs in a process of its own (signal handlers belong to the main thread of a process,
and pytest's must stay as they are). ``signal.pthread_kill`` aims the signal at a thread that is
not the main one, which is what the kernel sometimes does with a process-directed signal: a main
thread waiting in ``Event.wait()`` for a Python handler never wakes then (the hang of
``kachaka-lidar run --grpc``, docs/grpc.md "Stopping"); :class:`StopSignals` must.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
# generous: each script ends in well under a second; only a hang (the bug) reaches it
EXIT_TIMEOUT = 60.0

pytestmark = pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="POSIX signals")


def _run(script: str) -> str:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(script)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=EXIT_TIMEOUT, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("when", ["before the wait", "during the wait"])
def test_a_signal_handled_on_another_thread_ends_the_wait(signum: signal.Signals,
                                                           when: str) -> None:
    """Sent before the main thread waits or while it waits (either order must work, so the
    pause in the second case is no timing assumption)."""
    out = _run(f"""
        import signal, threading, time
        from kachaka_lidar_control.grpc.signals import StopSignals

        def deliver(pause):
            time.sleep(pause)
            # the C handler runs on this thread, not on the main one
            signal.pthread_kill(threading.get_ident(), {int(signum)})

        signals = StopSignals()
        pause = {0.0 if when == "before the wait" else 0.3}
        thread = threading.Thread(target=deliver, args=(pause,))
        thread.start()
        if {when == "before the wait"!r}:
            thread.join()
        print(signals.wait().name, signals.received.name)
        thread.join()
        signals.close()
    """)
    assert out.split() == [signum.name, signum.name]


def test_a_repeated_signal_is_ignored_and_close_restores_the_handlers() -> None:
    out = _run("""
        import os, signal
        from kachaka_lidar_control.grpc.signals import StopSignals

        def mine(signum, frame):
            print("mine", signum)

        signal.signal(signal.SIGTERM, mine)
        signals = StopSignals()
        print(signals.received)
        os.kill(os.getpid(), signal.SIGINT)
        print(signals.wait().name)
        os.kill(os.getpid(), signal.SIGINT)   # a second one, e.g. a second Ctrl+C while stopping
        os.kill(os.getpid(), signal.SIGTERM)
        print(signals.wait().name)             # still the first; nothing was raised
        signals.close()
        signals.close()                        # idempotent
        print(signal.getsignal(signal.SIGINT) is signal.default_int_handler,
              signal.getsignal(signal.SIGTERM) is mine)
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):
                pass
        except KeyboardInterrupt:
            print("KeyboardInterrupt")
    """)
    assert out.split() == ["None", "SIGINT", "SIGINT", "True", "True", "KeyboardInterrupt"]


def test_it_refuses_a_thread_other_than_the_main_one() -> None:
    out = _run("""
        import threading
        from kachaka_lidar_control.grpc.signals import StopSignals

        def build():
            try:
                StopSignals()
            except (ValueError, RuntimeError) as exc:
                print(type(exc).__name__)

        thread = threading.Thread(target=build)
        thread.start()
        thread.join()
    """)
    assert out.strip() in {"ValueError", "RuntimeError"}

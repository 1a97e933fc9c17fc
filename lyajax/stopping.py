"""Stopping a run cleanly: SIGINT/SIGTERM/SIGUSR1 and a wall-clock budget.

Batch schedulers end a job with SIGTERM (SLURM, Kubernetes; SIGKILL follows after a grace
period) and SLURM can send SIGUSR1 ahead of the time limit (``--signal=USR1@120``). While a
:class:`StopGuard` is active, each of these raises :class:`Stopped` (a ``KeyboardInterrupt``)
in the main thread, like Ctrl-C does, so the driver can write a checkpoint and print the
resume command. Python runs the handler only between bytecodes, so a compiled chunk that is
running finishes first. Inside :meth:`StopGuard.critical` (a checkpoint being written) the
signal is deferred until the section ends; once a stop is under way further signals are
only noted, so a second Ctrl-C cannot tear the final checkpoint.

A compiled call can run for minutes (a long chunk, an MJX compile) and Python code waits
for it. A watcher thread, fed by :func:`signal.set_wakeup_fd`, sees signals at once: if the
first one has not been handled after :data:`NOTICE_S` seconds it says the run is waiting
for that call, and a second signal before the call returns exits the process at once
(``os._exit``, same exit status). Nothing is torn by that: checkpoints and ``metrics.csv``
are written atomically, so the run keeps its last checkpoint and loses only the work after
it. The watcher is not started outside the main thread or where another wakeup fd is set
(an asyncio loop, a notebook kernel); there the first signal still waits for the call.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator

#: Signals that stop a run; exit status = 128 + signal number (the shell's convention).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)

#: Seconds a first signal may wait for Python before the watcher says why it waits.
NOTICE_S = 1.0


def exit_code(signum: int) -> int:
    """The exit status of a run stopped by ``signum``: 130 SIGINT, 143 SIGTERM, 138 SIGUSR1."""
    return 128 + int(signum)


class Stopped(KeyboardInterrupt):
    """The run was stopped by a signal (``signum``); the driver checkpoints and re-raises."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)
        self.exit_code = exit_code(signum)


class StopGuard:
    """Context manager turning stop signals into :class:`Stopped` (main thread only).

    Outside the main thread (where Python cannot install handlers) it does nothing.
    """

    def __init__(self) -> None:
        self._old: dict[int, object] = {}
        self._depth = 0  # nesting of critical sections
        self.pending: int | None = None  # a signal deferred by a critical section
        self.stopping = False  # a Stopped has been raised: later signals are only noted
        self.reported = False  # the driver has printed where the run stopped
        #: What an immediate exit keeps; the driver updates it after each checkpoint.
        self.exit_note = "no checkpoint has been written yet"
        self._handled = threading.Event()  # the Python-level handler has run
        self._pipe: tuple[int, int] | None = None  # the watcher's wakeup pipe (read, write)

    def __enter__(self) -> StopGuard:
        if threading.current_thread() is threading.main_thread():
            for s in STOP_SIGNALS:
                self._old[s] = signal.signal(s, self._handle)
            self._start_watcher()
        return self

    def __exit__(self, *exc) -> None:
        if self._pipe is not None:
            signal.set_wakeup_fd(-1)
            os.close(self._pipe[1])  # the watcher reads end-of-file and ends
            self._pipe = None
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old.clear()

    def _start_watcher(self) -> None:
        """Route signal numbers to a daemon thread through a wakeup pipe (main thread)."""
        r, w = os.pipe()
        os.set_blocking(w, False)
        previous = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        if previous != -1:  # another loop's wakeup fd: give it back, no watcher
            signal.set_wakeup_fd(previous)
            os.close(r)
            os.close(w)
            return
        self._pipe = (r, w)
        threading.Thread(
            target=self._watch, args=(r,), name="lyajax-stop-watch", daemon=True
        ).start()

    def _watch(self, fd: int) -> None:
        """Count stop signals as they arrive, even while the main thread waits in C."""
        seen = 0
        try:
            while data := os.read(fd, 64):
                for signum in data:
                    if signum not in STOP_SIGNALS:
                        continue
                    seen += 1
                    if seen == 1:
                        threading.Thread(target=self._notice, args=(signum,), daemon=True).start()
                    elif not self._handled.is_set():
                        self._exit_now(signum)
        finally:
            os.close(fd)

    def _notice(self, signum: int) -> None:
        """Say why a first signal waits, unless Python handled it within NOTICE_S."""
        if not self._handled.wait(NOTICE_S):
            name = signal.Signals(signum).name
            print(
                f"{name} received: waiting for the running compiled call (a chunk or a "
                f"compile) to return, then a checkpoint is written; send {name} again to "
                f"exit at once ({self.exit_note})",
                file=sys.stderr,
                flush=True,
            )

    def _exit_now(self, signum: int) -> None:
        name = signal.Signals(signum).name
        print(
            f"{name} received again before the running call returned: exiting now "
            f"(status {exit_code(signum)}); {self.exit_note}",
            file=sys.stderr,
            flush=True,
        )
        os._exit(exit_code(signum))

    def _handle(self, signum: int, frame) -> None:
        self._handled.set()
        name = signal.Signals(signum).name
        if self.stopping:
            print(f"{name} received again: still writing the checkpoint", file=sys.stderr)
        elif self._depth:
            self.pending = signum
        else:
            self.stopping = True
            raise Stopped(signum)

    @contextlib.contextmanager
    def critical(self) -> Iterator[None]:
        """Defer stop signals until the block ends (then raise the deferred one)."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
        if not self._depth and self.pending is not None and not self.stopping:
            signum, self.pending = self.pending, None
            self.stopping = True
            raise Stopped(signum)


class Budget:
    """A wall-clock budget: stop before a chunk that would not end before ``deadline``.

    The estimate for the next chunk is the slowest chunk so far plus the slowest
    checkpoint write, each with a 10 % margin (chunks of one run take nearly equal times).
    """

    clock = staticmethod(time.monotonic)  # the clock of ``deadline`` (tests replace it)

    def __init__(self, deadline: float | None):
        self.deadline = deadline  # a time.monotonic() value, or None for no budget
        self.chunk_s = 0.0
        self.save_s = 0.0

    def record_chunk(self, seconds: float) -> None:
        self.chunk_s = max(self.chunk_s, seconds)

    def record_save(self, seconds: float) -> None:
        self.save_s = max(self.save_s, seconds)

    def next_chunk_fits(self) -> bool:
        """Whether the next chunk and a checkpoint after it end before the deadline."""
        if self.deadline is None:
            return True
        return self.clock() + 1.1 * (self.chunk_s + self.save_s) < self.deadline

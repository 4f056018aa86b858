"""What the tool needs of its own process: the cores it may use, a SIGTERM that cleans up, and
interrupts that a batch honours in its own time."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any, Self

__all__ = [
    "AfterWork",
    "Interrupts",
    "Terminated",
    "after_work",
    "available_cores",
    "exit_on_sigterm",
]

# What signal.signal takes and returns: a function, SIG_DFL or SIG_IGN, or None (a handler not
# installed from Python).
_Handler = Callable[[int, FrameType | None], Any] | int | signal.Handlers | None


def available_cores() -> int:
    """The number of cores this process may run on (its CPU set where the system tells it).

    Examples
    --------
    >>> available_cores() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not every platform has CPU sets
        return max(1, os.cpu_count() or 1)


class Terminated(SystemExit):
    """SIGTERM, raised where the program is (:func:`exit_on_sigterm`): a SystemExit with status
    143, so that ``finally`` blocks run and files being written are removed, as on Ctrl-C."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(128 + signum)


class AfterWork(BaseException):
    """An interrupt (Ctrl-C or SIGTERM) that came once a piece of work was complete (a signal
    held back while a trial's outputs moved into place): it stops the program as the signal does,
    and carries the work's result, so that its caller (a batch worker) can still report it.

    Attributes
    ----------
    completed : the result of the work done before the signal.
    """

    completed: Any


class InterruptedAfterWork(AfterWork, KeyboardInterrupt):
    """Ctrl-C after the work was complete (:class:`AfterWork`)."""

    def __init__(self, completed: Any):
        super().__init__("interrupted after the work was complete")
        self.completed = completed


class TerminatedAfterWork(AfterWork, Terminated):
    """SIGTERM after the work was complete (:class:`AfterWork`)."""

    def __init__(self, completed: Any, code: int | str | None = 128 + signal.SIGTERM):
        SystemExit.__init__(self, code)
        self.completed = completed


def after_work(interrupt: BaseException, completed: Any) -> AfterWork | None:
    """The interrupt that stops the program once ``completed`` is done: Ctrl-C or SIGTERM as
    :class:`AfterWork`, carrying it; None for any other exception (raise it as it is)."""
    if isinstance(interrupt, Terminated):
        return TerminatedAfterWork(completed, interrupt.code)
    if isinstance(interrupt, KeyboardInterrupt):
        return InterruptedAfterWork(completed)
    return None


def exit_on_sigterm() -> None:
    """Turn SIGTERM into :class:`Terminated`, so that files being written are removed, as on
    Ctrl-C. Only the first: a second SIGTERM while that cleanup runs (a process group's and its
    parent's, say) is ignored rather than cut it short; SIGKILL still ends the process."""

    def handler(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated(signum)

    signal.signal(signal.SIGTERM, handler)


class Interrupts:
    """SIGINT and SIGTERM during a block, recorded instead of raised, for a batch to honour.

    The first SIGINT (Ctrl-C) asks to stop soon (:attr:`soft`): start nothing new, let what runs
    finish. A second SIGINT, or a SIGTERM, asks to stop now (:attr:`hard`). With
    ``raise_on_hard`` the request to stop now is also raised where the program is
    (KeyboardInterrupt for SIGINT, :class:`Terminated` for SIGTERM), for work done in this
    process; without, only the next signal after it is. After every signal :meth:`fileno`
    (a pipe) is readable, so that a loop waiting on other processes wakes up. A handler raises
    once at most, so that the cleanup the exception starts is not cut short by another signal.

    Handlers are installed only in the main thread (elsewhere the block runs as without); the
    ones in place before are restored on leaving.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, *, raise_on_hard: bool = False):
        self.raise_on_hard = raise_on_hard
        self.signals: list[int] = []
        self._previous: dict[int, _Handler] = {}
        self._pipe: tuple[int, int] | None = None
        self._raised = False

    def __enter__(self) -> Self:
        self._pipe = os.pipe()
        for fd in self._pipe:
            try:
                os.set_blocking(fd, False)
            except (AttributeError, OSError):  # Windows before 3.12: see drain
                pass
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}
        for fd in self._pipe or ():
            os.close(fd)
        self._pipe = None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.signals.append(signum)
        pipe = self._pipe
        if pipe is not None:  # None once closed
            try:
                os.write(pipe[1], b"\0")
            except OSError:  # the pipe is full (nobody reads it yet) or closed
                pass
        if not self._raised and self._hard_requests() > (0 if self.raise_on_hard else 1):
            self._raised = True
            raise KeyboardInterrupt if signum == signal.SIGINT else Terminated(signum)

    def _hard_requests(self) -> int:
        """Requests to stop now so far: every SIGTERM and every SIGINT after the first."""
        n_int = self.signals.count(signal.SIGINT)
        return self.signals.count(signal.SIGTERM) + max(0, n_int - 1)

    @property
    def first(self) -> int | None:
        """The first signal received, or None."""
        return self.signals[0] if self.signals else None

    @property
    def soft(self) -> bool:
        """Asked to stop soon (one SIGINT), not now."""
        return self.signals == [signal.SIGINT]

    @property
    def hard(self) -> bool:
        """Asked to stop now (a second SIGINT, or a SIGTERM)."""
        return self._hard_requests() > 0

    def fileno(self) -> int:
        """A file descriptor readable once a signal has come (:meth:`drain` empties it)."""
        assert self._pipe is not None, "Interrupts.fileno() outside its with block"
        return self._pipe[0]

    def drain(self) -> None:
        """Empty the pipe behind :meth:`fileno` (where it does not block: POSIX)."""
        if os.name != "posix" or self._pipe is None:  # None once closed
            return
        try:
            while os.read(self._pipe[0], 512):
                pass
        except BlockingIOError:
            pass

"""Local worker processes for a batch: one task at a time each, stoppable, none outliving it.

:class:`concurrent.futures.ProcessPoolExecutor` does not fit a batch that a user interrupts: a
worker that gets the terminal's SIGINT (or a SIGTERM) in a task reports it as that task's
exception and takes the next one; tasks already handed to its queue cannot be cancelled; leaving
the pool waits for every one of them; and a worker whose parent is killed waits for work
forever. Here:

- each worker holds one task at a time, so stopping means handing out no more;
- workers ignore SIGINT, which a terminal sends to the whole process group (and so do the C3D
  parser processes they start, which inherit that): the parent decides what an interrupt means;
- SIGTERM makes a worker raise :class:`~tcpe_cli.system.process.Terminated` where it is, so what it was
  writing is removed; that is how the parent stops a running task;
- each worker watches a pipe whose other end only the parent holds (its lifeline): however the
  parent ends, SIGKILL included, the pipe closes and the worker stops as on SIGTERM. (Linux's
  ``prctl(PR_SET_PDEATHSIG)`` would not do: a forkserver worker's parent is the fork server,
  which lives as long as any worker does; the fork server ends once the parent and every worker
  have.)
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from ..system.files import signals_held
from ..system.process import AfterWork, Interrupts, exit_on_sigterm

__all__ = ["PoolRun", "run_in_workers"]

#: Seconds a stopped worker gets to remove what it was writing before it is killed.
STOP_GRACE = 5.0


@dataclass
class PoolRun:
    """What became of the tasks that did not finish: ``stopped`` were running when the pool was
    told to stop now, ``not_started`` never ran (their keys, in task order)."""

    stopped: list[Any] = field(default_factory=list)
    not_started: list[Any] = field(default_factory=list)


def _worker_main(conn: Connection, lifeline: Connection, work: Callable[..., Any]) -> None:
    """A worker: run ``work(*args)`` for each args received on ``conn``, send back the result;
    end on None, on a closed ``conn`` or when ``lifeline`` closes (the parent is gone)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_on_sigterm()
    threading.Thread(target=_watch, args=(lifeline,), daemon=True).start()
    try:
        while (args := conn.recv()) is not None:
            try:
                result = work(*args)
            except AfterWork as interrupt:  # the task ended before the signal came in
                with signals_held():
                    conn.send(interrupt.completed)
                raise
            # a stop that comes while a finished task's result is sent waits until it is sent
            # whole: cut short, the parent would lose a trial whose outputs are in place
            with signals_held():
                conn.send(result)
    except (EOFError, OSError):  # the parent is gone or closed its end: nothing to report to
        pass


def _watch(lifeline: Connection) -> None:
    """Wait until the parent's end of ``lifeline`` closes, then stop this worker as SIGTERM does
    (what it was writing is removed)."""
    try:
        lifeline.poll(None)  # nothing is ever sent: it returns at end of file
    except (OSError, EOFError):
        pass
    os.kill(os.getpid(), signal.SIGTERM)


class _Worker:
    def __init__(self, context, lifeline: Connection, work: Callable[..., Any]):
        self.conn, child = context.Pipe()
        self.process = context.Process(
            target=_worker_main, args=(child, lifeline, work), daemon=True, name="tcpe-worker"
        )
        self.process.start()
        child.close()
        self.key: Any = None  # the task it runs, or None when idle
        self.stopping = False

    def give(self, key: Any, args: tuple) -> None:
        self.key = key
        try:
            self.conn.send(args)
        except OSError:  # it died already: its sentinel tells, and the task is reported lost
            pass

    def result(self) -> tuple[bool, Any]:
        """(True, result) if the worker sent one, else (False, None) (it died)."""
        try:
            if self.conn.poll():
                return True, self.conn.recv()
        except (EOFError, OSError):
            pass
        return False, None

    def death(self) -> str:
        code = self.process.exitcode
        if code is not None and code < 0:
            try:
                return f"the worker process was killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"the worker process was killed by signal {-code}"
        return f"the worker process ended with exit code {code}"

    def close(self) -> None:
        """Ask an idle worker to end."""
        try:
            self.conn.send(None)
        except OSError:
            pass


def run_in_workers(
    tasks: Sequence[tuple[Any, tuple]],
    work: Callable[..., Any],
    finish: Callable[[Any, Any], None],
    *,
    n_workers: int,
    context,
    interrupts: Interrupts | None = None,
    lost: Callable[[str], Any] = lambda message: message,
    on_stop_soon: Callable[[int], None] | None = None,
) -> PoolRun:
    """Run ``work(*args)`` for each (key, args) in ``n_workers`` processes; call
    ``finish(key, result)`` in this process as each ends.

    Parameters
    ----------
    tasks : (key, args) pairs; args must pickle.
    work : a module-level function (it is pickled by name).
    finish : called with each task's key and result, or ``lost(message)`` when its worker died
        (another worker then takes the remaining tasks).
    n_workers : worker processes at most.
    context : a multiprocessing context (forkserver or spawn: the workers must not inherit this
        process's open files and threads).
    interrupts : the signals to honour; when :attr:`Interrupts.soft`, no task starts any more and
        the running ones finish; when :attr:`Interrupts.hard`, the running ones are stopped
        (SIGTERM; the worker removes what it was writing).
    on_stop_soon : called once, with the number of running tasks, when asked to stop soon.

    Returns
    -------
    PoolRun : the tasks stopped and the tasks never started (both empty without an interrupt).

    Every worker has ended when this returns or raises.
    """
    queue = deque(tasks)
    workers: list[_Worker] = []
    run = PoolRun()
    lifeline_in, lifeline_out = context.Pipe(duplex=False)  # workers read; only we hold _out
    told_soon = False
    try:
        while True:
            stop = interrupts is not None and bool(interrupts.signals)
            if interrupts is not None and interrupts.hard:
                _stop_now(workers, finish, run)
                break
            if not stop:
                for w in workers:
                    if w.key is None and queue:
                        w.give(*queue.popleft())
                while len(workers) < n_workers and queue:
                    w = _Worker(context, lifeline_in, work)
                    workers.append(w)
                    w.give(*queue.popleft())
            else:
                for w in workers:
                    if w.key is None and not w.stopping:
                        w.stopping = True
                        w.close()
                if not told_soon and on_stop_soon is not None:
                    on_stop_soon(sum(w.key is not None for w in workers))
                told_soon = True
            busy = [w for w in workers if w.key is not None]
            if not busy and (stop or not queue):
                break
            waiting = [w.conn for w in busy] + [w.process.sentinel for w in workers]
            if os.name == "posix":  # the interrupts' pipe wakes the wait
                ready = set(wait(waiting + ([interrupts] if interrupts is not None else [])))
            else:  # Windows waits on handles, not on pipes' file descriptors: look again soon
                ready = set(wait(waiting, timeout=0.2))
            if interrupts is not None:
                interrupts.drain()
            for w in busy:
                if w.conn in ready:
                    got, result = w.result()
                    if got:
                        key, w.key = w.key, None
                        finish(key, result)
            for w in list(workers):
                if w.process.sentinel in ready or not w.process.is_alive():
                    w.process.join()
                    workers.remove(w)
                    if w.key is not None:
                        got, result = w.result()  # it may have sent its result, then died
                        if got:
                            finish(w.key, result)
                        elif interrupts is not None and interrupts.signals:
                            run.stopped.append(w.key)  # a signal to the group reached it too
                        else:
                            finish(w.key, lost(w.death()))
        run.not_started = [key for key, _ in queue]
        return run
    finally:
        _end(workers)
        lifeline_out.close()
        lifeline_in.close()


def _stop_now(workers: list[_Worker], finish, run: PoolRun) -> None:
    """Stop the running tasks (SIGTERM), wait for every worker; a task whose result came in
    meanwhile is finished, the others are stopped."""
    for w in workers:
        if w.key is None:
            w.close()
        if w.process.is_alive():
            w.process.terminate()
    deadline = time.monotonic() + STOP_GRACE
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.key is not None:
            got, result = w.result()
            if got:
                finish(w.key, result)
            else:
                run.stopped.append(w.key)
            w.key = None


def _end(workers: list[_Worker]) -> None:
    """End every worker: idle ones are asked to, the others get SIGTERM, then SIGKILL."""
    for w in workers:
        if w.process.is_alive():
            if w.key is None:
                w.close()
            else:
                w.process.terminate()
    deadline = time.monotonic() + STOP_GRACE
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            w.process.kill()
            w.process.join()
        w.conn.close()

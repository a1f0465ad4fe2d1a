"""Run a node's torch work on its main thread, whichever ROS callback thread asks for it.

rospy calls each service request and each subscription's messages on a thread of its own. On the
CPU, torch's OpenMP thread pool belongs to the thread that first ran a parallel operation (here
the main thread, which loads and warms up the model); another thread that runs the same work
gets a second pool, and on two cores the two compete. Measured on the development machine
(2 cores, 2 torch threads), a planner's request (990 sequences of 10 actions, shipped dynamics
model): 0.8-1.0 s on the main thread, 1.2-2.7 s on a new thread each time (``bench_dynamics``
prints both), and 2.1-3.3 s inside dynamics_server when it ran on rospy's service threads. The
nodes therefore hand their model calls to a ``MainThreadWorker`` and the callback waits.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")


class WorkerStoppedError(RuntimeError):
    """The worker stopped serving (the node shuts down) before it ran the job."""


class MainThreadWorker:
    """Jobs submitted from any thread, run one at a time, in order, by the thread in ``serve``.

    ``call`` blocks the calling thread until its job has run and returns the job's value or
    raises the job's exception. Called from the serving thread itself it runs the job at once.
    """

    def __init__(self) -> None:
        self._jobs: queue.Queue = queue.Queue()
        self._serving: threading.Thread | None = None
        self._stopped = threading.Event()

    def call(self, function: Callable[..., T], *args: Any) -> T:
        if threading.current_thread() is self._serving:
            return function(*args)
        if self._stopped.is_set():
            raise WorkerStoppedError("the node is shutting down")
        done = threading.Event()
        outcome: dict[str, Any] = {}

        def job() -> None:
            try:
                outcome["value"] = function(*args)
            except BaseException as error:  # handed to the caller, re-raised there
                outcome["error"] = error
            finally:
                done.set()

        self._jobs.put(job)
        while not done.wait(0.2):
            if self._stopped.is_set() and not done.is_set():
                raise WorkerStoppedError("the node shut down before the job ran")
        if "error" in outcome:
            raise outcome["error"]
        return outcome["value"]

    def serve(self, should_stop: Callable[[], bool], poll_s: float = 0.1) -> None:
        """Run submitted jobs on the calling thread until ``should_stop()`` is true (checked
        every ``poll_s`` while idle); then refuse new jobs and fail the ones still waiting."""
        self._serving = threading.current_thread()
        try:
            while not should_stop():
                try:
                    job = self._jobs.get(timeout=poll_s)
                except queue.Empty:
                    continue
                job()
        finally:
            self._stopped.set()

"""MainThreadWorker: jobs from other threads run on the serving thread, in order, and their
values and exceptions come back to the caller."""

import threading

import pytest

from rope_learning.main_thread import MainThreadWorker, WorkerStoppedError

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


def serve_while(worker: MainThreadWorker, clients: list[threading.Thread]) -> None:
    for client in clients:
        client.start()
    worker.serve(lambda: not any(c.is_alive() for c in clients), poll_s=0.01)
    for client in clients:
        client.join()


def test_jobs_run_on_the_serving_thread_and_answer_their_callers():
    worker = MainThreadWorker()
    ran_on, answers = [], {}

    def job(x):
        ran_on.append(threading.current_thread())
        return x * x

    def client(x):
        answers[x] = worker.call(job, x)

    serve_while(worker, [threading.Thread(target=client, args=(x,)) for x in range(6)])
    assert answers == {x: x * x for x in range(6)}
    assert ran_on == [threading.main_thread()] * 6


def test_an_exception_reaches_the_caller_and_the_worker_keeps_serving():
    worker = MainThreadWorker()
    seen = []

    def client():
        with pytest.raises(ValueError, match="bad value 3"):
            worker.call(lambda: (_ for _ in ()).throw(ValueError("bad value 3")))
        seen.append(worker.call(lambda: "after"))

    serve_while(worker, [threading.Thread(target=client)])
    assert seen == ["after"]


def test_a_call_from_the_serving_thread_runs_at_once():
    worker = MainThreadWorker()
    inline = []

    def client():
        inline.append(worker.call(lambda: worker.call(lambda: 7) + 1))

    serve_while(worker, [threading.Thread(target=client)])
    assert inline == [8]


def test_after_the_worker_stops_a_call_fails_instead_of_waiting():
    worker = MainThreadWorker()
    worker.serve(lambda: True)
    errors = []

    def client():
        try:
            worker.call(lambda: 1)
        except WorkerStoppedError as error:
            errors.append(str(error))

    thread = threading.Thread(target=client)
    thread.start()
    thread.join(timeout=5)
    assert not thread.is_alive() and errors == ["the node is shutting down"]


def test_a_job_waiting_when_the_worker_stops_fails():
    worker = MainThreadWorker()
    stop = threading.Event()
    outcome = []

    def client():
        try:
            worker.call(lambda: 1)
        except WorkerStoppedError as error:
            outcome.append(str(error))

    # The worker stops as soon as the client has queued its job, before running it.
    thread = threading.Thread(target=client)
    original_put = worker._jobs.put

    def put_then_stop(job):
        original_put(job)
        stop.set()

    worker._jobs.put = put_then_stop
    thread.start()
    stop.wait(5)
    worker.serve(lambda: True)
    thread.join(timeout=5)
    assert not thread.is_alive() and outcome == ["the node shut down before the job ran"]

"""linknet.executor: the same answers in this process, a local pool and a Dask cluster; a worker
killed mid-job costs that job a retry; a job failing every try is reported and the others finish."""

import os
import signal
import sys
import time

import pytest

from linknet.errors import LinknetError
from linknet.executor import JobFailed, PoolExecutor, SerialExecutor, make_executor

distributed = pytest.importorskip("distributed", reason="the 'cluster' extra is not installed")


def _scaled(shared, x):
    return shared * x * x


def _kill_once(shared, item):
    """Kills its own worker process the first time it runs item 2 (a marker file remembers)."""
    marker, x = item
    if x == 2 and not os.path.exists(marker):
        open(marker, "w").close()
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.05)
    return shared + x


def _raises_on_three(shared, x):
    if x == 3:
        raise RuntimeError(f"item {x} is cursed")
    if x == 4:
        return LinknetError("a user's mistake is a result, not a retry", "x.png")
    return x


@pytest.fixture(scope="module")
def cluster():
    import cloudpickle

    # the workers cannot import this test module: send its functions by value
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c.scheduler_address


def _executors(cluster):
    return {"serial": lambda: make_executor(1), "pool": lambda: make_executor(2),
            "cluster": lambda: make_executor(scheduler=cluster)}


def test_every_executor_gives_the_same_answers(cluster):
    answers = {}
    for name, make in _executors(cluster).items():
        with make() as executor:
            answers[name] = dict(executor.map(_scaled, 3, range(12)))
    assert answers["serial"] == {i: 3 * i * i for i in range(12)}
    assert answers["pool"] == answers["serial"] == answers["cluster"]


@pytest.mark.parametrize("kind", ["pool", "cluster"])
def test_a_killed_worker_costs_its_job_a_retry(kind, cluster, tmp_path):
    marker = str(tmp_path / "killed")
    with _executors(cluster)[kind]() as executor:
        got = dict(executor.map(_kill_once, 10, [(marker, x) for x in range(6)]))
    assert os.path.exists(marker)  # the worker did die
    assert got == {x: 10 + x for x in range(6)}


@pytest.mark.parametrize("kind", ["serial", "pool", "cluster"])
def test_a_job_failing_every_try_is_reported_and_the_others_finish(kind, cluster):
    with _executors(cluster)[kind]() as executor:
        got = dict(executor.map(_raises_on_three, None, range(6)))
    assert {k: v for k, v in got.items() if k not in (3, 4)} == {0: 0, 1: 1, 2: 2, 5: 5}
    assert isinstance(got[3], JobFailed) and "item 3 is cursed" in got[3].reason
    assert got[3].tries == (1 if kind == "serial" else 3)
    assert isinstance(got[4], LinknetError)


def test_pool_keeps_a_bounded_window_and_its_workers_go_away():
    executor = PoolExecutor(2, window=3)
    seen = []

    def items():
        for x in range(10):
            seen.append(x)
            yield x

    it = executor.map(_scaled, 1, items())
    next(it)
    assert len(seen) <= 4  # never the whole input at once
    it.close()  # an abandoned batch leaves no worker behind
    assert dict(executor.map(_scaled, 1, range(3))) == {0: 0, 1: 1, 2: 4}


def test_make_executor_choices(monkeypatch):
    assert isinstance(make_executor(1), SerialExecutor)
    assert isinstance(make_executor(3), PoolExecutor) and make_executor(3).workers == 3
    with pytest.raises(LinknetError, match="--workers"):
        make_executor(-1)
    monkeypatch.setenv("LINKNET_SCHEDULER", "tcp://127.0.0.1:9")
    monkeypatch.setattr("linknet.executor.CONNECT_TIMEOUT", "1s")
    with pytest.raises(LinknetError, match="cannot reach the Dask scheduler tcp://127.0.0.1:9"):
        make_executor(1)

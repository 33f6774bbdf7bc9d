"""GP fits and predictions in worker processes: the same result as threads, a fallback, a prompt stop."""
import os
import select
import signal
import subprocess
import sys
import textwrap
import threading
import warnings
from pathlib import Path

import numpy as np
import pytest

from pedsem_ros.activity import activity_model, workers
from pedsem_ros.activity.activity_model import (
    ACTIVITY_LAYERS,
    GP_TARGETS,
    ActivityModel,
    ActivityModelError,
    LearningStopped,
)
from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.core.processes import HelperLost
from test_activity_model import corridor_tracks

GP_PARAMS = {'max_hyper_points': 400}
GEOMETRY = GridGeometry(1.0, 45, 45, -2.0, -2.0)


@pytest.fixture(scope='module')
def by_threads():
    model = ActivityModel(gp_params=GP_PARAMS, backend='threads').fit(corridor_tracks(seed=4, n_each=6))
    return model, model.predict_layers(GEOMETRY)


def assert_same_model(a, layers_a, b, layers_b):
    for target in GP_TARGETS:
        assert a.gps_[target].hyperparameters_ == b.gps_[target].hyperparameters_
    for name in ACTIVITY_LAYERS:
        np.testing.assert_array_equal(layers_a[name], layers_b[name], err_msg=name)


def test_processes_give_exactly_the_threads_result(by_threads):
    try:
        model = ActivityModel(gp_params=GP_PARAMS, backend='processes').fit(corridor_tracks(seed=4, n_each=6))
        layers = model.predict_layers(GEOMETRY)
    finally:
        workers.shutdown_process_pool()
    assert_same_model(*by_threads, model, layers)


@pytest.mark.parametrize('backend', ['threads', 'processes'])
def test_predicting_each_gp_once_fitted_gives_the_same_layers(by_threads, backend):
    """fit_predict_layers starts a GP's prediction as soon as that GP is fitted (on two
    workers, the first two are predicted while the third is fitted): the same model and layers."""
    try:
        model = ActivityModel(gp_params=GP_PARAMS, backend=backend)
        layers = model.fit_predict_layers(corridor_tracks(seed=4, n_each=6), GEOMETRY)
    finally:
        workers.shutdown_process_pool()
    assert_same_model(*by_threads, model, layers)
    assert model.fit_seconds_ > 0.0 and model.predict_seconds_ > 0.0


def test_chained_jobs_start_as_soon_as_their_first_step_is_done():
    """On two workers, the jobs whose first step ends early go on to their second step while a
    slow first step still runs; the results come back in the jobs' order."""
    from concurrent.futures import ThreadPoolExecutor

    log = []
    others_chained = threading.Event()   # set once 'fast' and 'mid' have had their second step

    def first(name, slow):
        if slow:   # ends only once the others went on (or, for a chaining that waits for it, at the timeout)
            others_chained.wait(timeout=30.0)
        log.append(('first', name))
        return name

    def second(name, suffix):
        log.append(('second', name))
        if {('second', 'fast'), ('second', 'mid')} <= set(log):
            others_chained.set()
        return name + suffix

    with ThreadPoolExecutor(max_workers=2) as pool:
        pairs = activity_model._chained(pool.submit, first, [('slow', True), ('fast', False), ('mid', False)],
                                        (second, ('!',)))
    assert pairs == [('slow', 'slow!'), ('fast', 'fast!'), ('mid', 'mid!')]
    assert log.index(('second', 'fast')) < log.index(('first', 'slow'))
    assert log.index(('second', 'mid')) < log.index(('first', 'slow'))
    with ThreadPoolExecutor(max_workers=1) as pool:
        assert activity_model._chained(pool.submit, first, [('a', False), ('b', False)], None) == ['a', 'b']


def test_a_broken_pool_falls_back_to_threads(by_threads, monkeypatch):
    def dead_pool(*args):
        raise HelperLost('a worker was killed')

    monkeypatch.setattr(activity_model, 'submit', dead_pool)
    with pytest.warns(RuntimeWarning, match='learning in threads instead'):
        model = ActivityModel(gp_params=GP_PARAMS, backend='processes').fit(corridor_tracks(seed=4, n_each=6))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        layers = model.predict_layers(GEOMETRY)
    assert_same_model(*by_threads, model, layers)


def test_unknown_backend_is_refused():
    with pytest.raises(ActivityModelError, match='backend'):
        ActivityModel(backend='gpu').fit(corridor_tracks(seed=4, n_each=2))


def block(seconds=None, blas_threads=None):
    """A stand-in for a fit that does not end by itself (runs in a worker, until it is terminated)."""
    threading.Event().wait(seconds)
    return seconds


def test_shutdown_ends_a_running_fit_at_once():
    pool = workers.process_pool(1)
    assert pool.wait_started(60.0)
    running = workers.submit(1, block)
    assert running.running()                # the idle worker took it
    process = pool.helpers[0].process
    workers.shutdown_process_pool()         # returns although the job would never end
    assert process.poll() == -signal.SIGTERM
    assert isinstance(running.exception(timeout=0), HelperLost)
    # The next user gets a new pool.
    try:
        assert workers.submit(1, sum, [1, 2]).result(timeout=30) == 3
    finally:
        workers.shutdown_process_pool()


def test_a_worker_that_dies_fails_its_fit_and_the_next_pool_works():
    pool = workers.process_pool(1)
    assert pool.wait_started(60.0)
    running = workers.submit(1, block)
    os.kill(pool.pids[0], signal.SIGKILL)
    assert isinstance(running.exception(timeout=30), HelperLost)
    with pytest.raises(HelperLost):
        pool.submit(sum, [1])                # broken: refuses further work ...
    try:
        assert workers.submit(1, sum, [1, 2]).result(timeout=30) == 3   # ... and is replaced
    finally:
        workers.shutdown_process_pool()


def test_shutdown_during_learning_stops_it_without_a_second_try_in_threads(monkeypatch):
    model = ActivityModel(backend='processes', n_jobs=1)
    outcome = {}
    submitted = threading.Event()
    real_submit = activity_model.submit

    def submit_and_tell(*args):
        future = real_submit(*args)
        submitted.set()
        return future

    monkeypatch.setattr(activity_model, 'submit', submit_and_tell)

    def learn():
        try:
            outcome['result'] = model._map_gps(block, [(None,), (None,)])
        except Exception as err:  # noqa: BLE001 - the test inspects it
            outcome['error'] = err

    learner = threading.Thread(target=learn)
    learner.start()
    assert submitted.wait(timeout=60.0)
    workers.shutdown_process_pool()
    learner.join(timeout=30.0)
    assert not learner.is_alive()
    assert isinstance(outcome.get('error'), LearningStopped), outcome


def test_a_script_without_a_main_guard_runs_once(tmp_path):
    """Workers start without importing the parent's script (multiprocessing would run it again in each)."""
    script = tmp_path / 'unguarded.py'
    script.write_text(textwrap.dedent(f"""
        import sys
        sys.path[:0] = {[str(Path(__file__).resolve().parent), str(Path(__file__).resolve().parents[1])]!r}
        from pedsem_ros.activity.activity_model import ActivityModel
        from test_activity_model import corridor_tracks
        print('script body runs', flush=True)
        model = ActivityModel(gp_params={{'max_hyper_points': 200}}, backend='processes')
        model.fit(corridor_tracks(seed=4, n_each=2))
        print('fitted', sorted(model.gps_), flush=True)
    """))
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count('script body runs') == 1, done.stdout
    assert "fitted ['speed', 'vx', 'vy']" in done.stdout
    assert 'Traceback' not in done.stderr and 'RuntimeWarning' not in done.stderr, done.stderr


def test_workers_end_when_their_parent_is_killed(tmp_path):
    """SIGKILL leaves the parent no chance to shut the pool down: the workers must end by themselves."""
    script = tmp_path / 'parent.py'
    script.write_text(textwrap.dedent(f"""
        import os, sys, time
        sys.path[:0] = {[str(Path(__file__).resolve().parents[1])]!r}
        from pedsem_ros.activity import workers
        pool = workers.warm_up_process_pool(2)
        assert pool.wait_started(60.0)
        print(' '.join(str(pid) for pid in pool.pids), flush=True)
        sys.stdin.read()   # until it is killed
    """))
    parent = subprocess.Popen([sys.executable, str(script)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True, cwd=tmp_path)
    try:
        pids = [int(pid) for pid in parent.stdout.readline().split()]
        assert len(pids) == 2
        assert all(process_alive(pid) for pid in pids)
    finally:
        parent.kill()
        parent.wait(timeout=30)
    assert all(wait_for_exit(pid, timeout=20.0) for pid in pids), 'orphaned GP workers'


def wait_for_exit(pid, timeout):
    """Wait (on a pidfd, no polling) until process ``pid`` has ended; False after ``timeout`` s.
    Works for processes that are not our children (the helpers are the forkserver's)."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True
    try:
        readable, _, _ = select.select([fd], [], [], timeout)
        return bool(readable) or not process_alive(pid)
    finally:
        os.close(fd)


def process_alive(pid):
    """Whether ``pid`` runs (a zombie, or a process that has gone, does not)."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False

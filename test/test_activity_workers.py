"""GP fits and predictions in worker processes: the same result as threads, a fallback, a prompt stop."""
import subprocess
import sys
import textwrap
import threading
import time
import warnings
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
import pytest

from pedsem_ros.activity import activity_model, workers
from pedsem_ros.activity.activity_model import (ACTIVITY_LAYERS, GP_TARGETS, ActivityModel, ActivityModelError,
                                               LearningStopped)
from pedsem_ros.core.grid import GridGeometry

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

    def first(name, seconds):
        time.sleep(seconds)
        log.append(('first', name))
        return name

    def second(name, suffix):
        log.append(('second', name))
        return name + suffix

    with ThreadPoolExecutor(max_workers=2) as pool:
        pairs = activity_model._chained(pool.submit, first, [('slow', 1.0), ('fast', 0.0), ('mid', 0.1)],
                                        (second, ('!',)))
    assert pairs == [('slow', 'slow!'), ('fast', 'fast!'), ('mid', 'mid!')]
    assert log.index(('second', 'fast')) < log.index(('first', 'slow'))
    assert log.index(('second', 'mid')) < log.index(('first', 'slow'))
    with ThreadPoolExecutor(max_workers=1) as pool:
        assert activity_model._chained(pool.submit, first, [('a', 0.0), ('b', 0.0)], None) == ['a', 'b']


def test_a_broken_pool_falls_back_to_threads(by_threads, monkeypatch):
    def dead_pool(*args):
        raise BrokenProcessPool('a worker was killed')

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


def test_shutdown_ends_a_running_fit_at_once():
    running = workers.submit(1, time.sleep, 60.0)
    pool = workers.process_pool(1)
    deadline = time.monotonic() + 30.0
    while not running.running() and time.monotonic() < deadline:
        time.sleep(0.01)
    processes = list(pool._processes.values())
    assert running.running() and len(processes) == 1
    started = time.monotonic()
    workers.shutdown_process_pool()
    assert time.monotonic() - started < 10.0
    assert not processes[0].is_alive()
    # The next user gets a new pool.
    try:
        assert workers.submit(1, sum, [1, 2]).result(timeout=30) == 3
    finally:
        workers.shutdown_process_pool()


def sleep_for(seconds, blas_threads):
    """A stand-in for a long GP fit (runs in a worker)."""
    time.sleep(seconds)
    return seconds


def test_shutdown_during_learning_stops_it_without_a_second_try_in_threads():
    model = ActivityModel(backend='processes', n_jobs=1)
    outcome = {}

    def learn():
        try:
            outcome['result'] = model._map_gps(sleep_for, [(60.0,), (60.0,)])
        except Exception as err:  # noqa: BLE001 - the test inspects it
            outcome['error'] = err

    learner = threading.Thread(target=learn)
    learner.start()
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and 'result' not in outcome and not workers.process_pool(1)._processes:
        time.sleep(0.01)
    time.sleep(0.5)   # the worker has taken the first task
    started = time.monotonic()
    workers.shutdown_process_pool()
    learner.join(timeout=30.0)
    assert not learner.is_alive() and time.monotonic() - started < 10.0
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
        workers.warm_up_process_pool(2).join()
        print(' '.join(str(p.pid) for p in workers.process_pool(2)._processes.values()), flush=True)
        time.sleep(120)
    """))
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        pids = [int(pid) for pid in parent.stdout.readline().split()]
        assert len(pids) == 2
        assert all(process_alive(pid) for pid in pids)
    finally:
        parent.kill()
        parent.wait(timeout=30)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and any(process_alive(pid) for pid in pids):
        time.sleep(0.1)
    assert not any(process_alive(pid) for pid in pids), 'orphaned GP workers'


def process_alive(pid):
    """Whether ``pid`` runs (a zombie, or a process that has gone, does not)."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False

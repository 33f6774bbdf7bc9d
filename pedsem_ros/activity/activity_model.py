"""End-to-end activity learning: completed tracks -> the activity layer ``A_ij`` of every cell (paper III).

Pipeline (tracks in ``map``):

1. classify every track as moving / static / noisy (:mod:`.track_classification`); only moving
   tracks go on;
2. cluster the moving tracks into A and B by Algorithm 1 (:mod:`.clustering`);
3. training tuples: those of cluster A, plus those of cluster B with the velocity turned by 180 deg
   (``v -> -v``; the speed is unchanged), so the model stands for both directions;
4. three GP regressions on position (:mod:`.gp`): speed, ``v_x`` and ``v_y``, each with its own
   hyperparameters (run concurrently by ``n_jobs`` threads or worker processes, :mod:`.workers`);
5. per cell: ``speed_mean/var``, ``vx_mean/var``, ``vy_mean/var``, the circular mean and variance of
   the projected normal ``N((mu_vx, mu_vy), diag(var_vx, var_vy))`` (:mod:`.circular`), the count
   of distinct moving tracks through the cell (:mod:`.track_counts`) and ``observed`` (every
   GP's posterior variance below ``observed_var_ratio`` x its prior variance; the speed GP alone
   would not do, as a near-constant speed field learns a length scale of tens of metres);
6. per cell, the travel sense: the Beta posterior mean and variance of ``p_A``, the local share
   of cluster-A flow (:mod:`.travel_sense`), so that the velocity density there is
   ``p_A N(mu, S) + (1 - p_A) N(-mu, S)``; :meth:`ActivityModel.predict_points` also gives the
   signed ``dominant_direction`` where the flow is one-way (:func:`.travel_sense.dominant_direction`).

The layers are exactly those of the "Activity layers" table of docs/interfaces.md
(:data:`ACTIVITY_LAYERS`), predicted in row bands so memory stays bounded on a 1.07 M-cell grid.
"""
from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, ThreadPoolExecutor, wait
from typing import Any

import numpy as np

from ..core.grid import GridGeometry, GridMap
from ..core.processes import HelperLost
from ..core.tracks import Track
from .circular import projected_normal_direction
from .clustering import CLUSTER_A, CLUSTER_B, BidirectionalClustering
from .gp import SparseGPRegressor
from .local_spread import LocalVelocitySpread, weighted_bidirectional_logpdf_cov
from .track_classification import TrackClass, TrackClassifier
from .track_counts import track_counts
from .travel_sense import SENSE_LABELS, TravelSense, cluster_senses, dominant_direction, field_senses
from .workers import BACKENDS, blas_limit, discard_process_pool, fit_gp, predict_gp, shutdown_count, submit

__all__ = ['ACTIVITY_LAYERS', 'GP_TARGETS', 'ActivityModelError', 'LearningStopped', 'ActivityModel',
           'training_tuples']


#: Layer names of ``activity/layers`` (docs/interfaces.md, "Activity layers"), in order.
ACTIVITY_LAYERS = ('speed_mean', 'speed_var', 'vx_mean', 'vx_var', 'vy_mean', 'vy_var',
                   'direction_mean', 'direction_var', 'track_count', 'observed', 'p_a_mean', 'p_a_var')
#: The three regressions, in the order of the layers.
GP_TARGETS = ('speed', 'vx', 'vy')


class ActivityModelError(ValueError):
    """The activity model cannot be learned from these tracks (e.g. no moving track)."""


class LearningStopped(ActivityModelError):
    """The worker processes were shut down (Ctrl-C, node shutdown) while they were learning."""


def training_tuples(tracks: Sequence[Track], clusters: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Positions (n, 2) and targets ``speed``, ``vx``, ``vy`` with cluster B turned by 180 deg."""
    if len(tracks) == 0:
        return np.zeros((0, 2)), {name: np.zeros(0) for name in GP_TARGETS}
    xy = np.concatenate([t.xy for t in tracks])
    sign = np.concatenate([np.full(len(t), 1.0 if c == CLUSTER_A else -1.0) for t, c in zip(tracks, clusters)])
    v = np.concatenate([t.v for t in tracks]) * sign[:, None]
    return xy, {'speed': np.hypot(v[:, 0], v[:, 1]), 'vx': v[:, 0], 'vy': v[:, 1]}


def _chained(submit_one: Callable[..., Future[Any]], first: Callable[..., Any], per_args: Sequence[tuple[Any, ...]],
             then: tuple[Callable[..., Any], tuple[Any, ...]] | None) -> list[Any]:
    """``first(*args)`` for each ``args`` through ``submit_one(function, *args) -> Future``, in
    order; with ``then = (second, more)``, ``(r, second(r, *more))`` pairs, each ``second`` submitted
    as soon as its ``r`` is ready."""
    futures = [submit_one(first, *args) for args in per_args]
    if then is None:
        return [future.result() for future in futures]
    second, more = then
    following: dict[int, Future[Any]] = {}
    waiting = {future: i for i, future in enumerate(futures)}
    while waiting:
        done, _ = wait(waiting, return_when=FIRST_COMPLETED)
        for future in done:
            following[waiting.pop(future)] = submit_one(second, future.result(), *more)
    return [(futures[i].result(), following[i].result()) for i in range(len(futures))]


class ActivityModel:
    """Learn the activity layer from completed tracks (module docstring).

    Args:
        classifier: the track classifier (default thresholds if None).
        distance_const: the constant ``c`` of the clustering similarity, m.
        gp_params: keyword arguments of :class:`~pedsem_ros.activity.gp.SparseGPRegressor`, for
            all three GPs, or a mapping ``{'speed': {...}, 'vx': {...}, 'vy': {...}}``.
        observed_var_ratio: a cell is observed when each GP's variance is below ``ratio`` x its prior.
        n_jobs: threads or worker processes that fit and predict the three GPs concurrently.
        backend: ``'threads'`` (of this process) or ``'processes'`` (the shared worker pool of
            :mod:`.workers`: parallel on several cores, and off this process's interpreter lock).
            Both give the same result.
        blas_threads: BLAS threads while learning (None leaves the library default). One thread
            per job avoids OpenBLAS oversubscription on small matrices.
        random_state: seed of the GPs' subsampling and restarts.
        sense_labels: what says whether a training tuple goes the cluster-A way, for the travel
            sense (:mod:`.travel_sense`): ``'field'`` (its velocity against the learned field) or
            ``'clusters'`` (its track's cluster).

    Attributes set by :meth:`fit`: ``track_classes_`` (per input track), ``track_features_``,
    ``moving_tracks_``, ``clusters_`` (per moving track), ``clustering_``, ``travel_sense_``
    (:class:`~pedsem_ros.activity.travel_sense.TravelSense`), ``gps_`` (dict by target),
    ``n_tuples_``, ``fit_seconds_``.
    """

    def __init__(self, classifier: TrackClassifier | None = None, distance_const: float = 1.0,
                 gp_params: Mapping[str, Any] | None = None, observed_var_ratio: float = 0.5,
                 n_jobs: int = 2, backend: str = 'threads', blas_threads: int | None = 1,
                 random_state: int = 0, sense_labels: str = 'field') -> None:
        self.classifier = classifier
        self.sense_labels = sense_labels
        self.distance_const = distance_const
        self.gp_params = gp_params
        self.observed_var_ratio = observed_var_ratio
        self.n_jobs = n_jobs
        self.backend = backend
        self.blas_threads = blas_threads
        self.random_state = random_state

    def _gp_kwargs(self, target: str) -> dict[str, Any]:
        params = dict(self.gp_params or {})
        if set(params) & set(GP_TARGETS):
            params = dict(params.get(target, {}))
        params.setdefault('random_state', self.random_state)
        return params

    def _map_gps(self, function: Callable[..., Any], per_target: Sequence[tuple[Any, ...]],
                 then: tuple[Callable[..., Any], tuple[Any, ...]] | None = None) -> list[Any]:
        """``function(*args, blas_threads)`` for each target's ``args``, by :attr:`backend`, in order.

        With ``then = (second, more)``, each result ``r`` goes on to ``second(r, *more,
        blas_threads)`` as soon as it is ready, and the ``(r, second's result)`` pairs are
        returned: with three GPs on two workers, one worker predicts the first two GPs while the
        other fits the third, instead of waiting for it.
        """
        jobs = max(1, int(self.n_jobs))
        if self.backend == 'processes':
            shutdowns = shutdown_count()
            try:
                return _chained(lambda fn, *args: submit(jobs, fn, *args, self.blas_threads), function,
                                per_target, then)
            except (HelperLost, CancelledError, OSError) as err:
                if shutdown_count() != shutdowns:  # stopped on purpose: no second try in threads
                    raise LearningStopped('the GP worker processes were shut down while learning') from err
                discard_process_pool()  # a worker died, or no process can start here
                warnings.warn(f'GP worker processes failed ({err!r}); learning in threads instead',
                              RuntimeWarning, stacklevel=3)
        # BLAS limits are per process: set once around the threads, not by each thread.
        with blas_limit(self.blas_threads), ThreadPoolExecutor(max_workers=jobs) as pool:
            def submit_thread(fn: Callable[..., Any], *args: Any) -> Future[Any]:
                return pool.submit(fn, *args, None)

            return _chained(submit_thread, function, per_target, then)

    def fit(self, tracks: Sequence[Track]) -> ActivityModel:
        """Classify, cluster and learn the three GPs from ``tracks`` (in ``map``)."""
        start = time.perf_counter()
        fitted = self._map_gps(fit_gp, self._gp_training(tracks))
        self.gps_: dict[str, SparseGPRegressor] = dict(zip(GP_TARGETS, fitted))
        self._fit_travel_sense()
        self.fit_seconds_ = time.perf_counter() - start
        return self

    def fit_predict_layers(self, tracks: Sequence[Track], geometry: GridGeometry) -> GridMap:
        """``fit(tracks).predict_layers(geometry)``, with the same result, but each GP's prediction
        starts as soon as that GP is fitted (sooner done when there are fewer workers than GPs).
        ``fit_seconds_`` then covers the GPs' predictions too, ``predict_seconds_`` only the
        layers made from them."""
        start = time.perf_counter()
        pairs = self._map_gps(fit_gp, self._gp_training(tracks), then=(predict_gp, (geometry,)))
        self.gps_ = dict(zip(GP_TARGETS, [gp for gp, _ in pairs]))
        self._fit_travel_sense()
        self.fit_seconds_ = time.perf_counter() - start
        return self._layers(geometry, [prediction for _, prediction in pairs], time.perf_counter())

    def _fit_travel_sense(self) -> None:
        """The travel-sense model from the moving tracks, with senses by :attr:`sense_labels`, and
        the local spread of their velocities about the field (:mod:`.local_spread`)."""
        with blas_limit(self.blas_threads):
            if self.sense_labels == 'clusters':
                along = cluster_senses(self.moving_tracks_, self.clusters_)
            xy = np.concatenate([t.xy for t in self.moving_tracks_])
            v = np.concatenate([t.v for t in self.moving_tracks_])
            field = np.column_stack([self.gps_[t].predict(xy, return_var=False)[0] for t in ('vx', 'vy')])
            if self.sense_labels != 'clusters':
                along = field_senses(v, field)
            self.travel_sense_ = TravelSense().fit(self.moving_tracks_, along)
            residuals = v - np.where(along, 1.0, -1.0)[:, None] * field
            self.velocity_spread_ = LocalVelocitySpread().fit(self.moving_tracks_, residuals)

    def _gp_training(self, tracks: Sequence[Track]) -> list[tuple[Any, ...]]:
        """Classify and cluster ``tracks`` (setting the fitted attributes but ``gps_``); each
        GP's ``(X, y, params)``."""
        if not (0.0 < self.observed_var_ratio <= 1.0):
            raise ActivityModelError('observed_var_ratio must be in (0, 1]')
        if self.sense_labels not in SENSE_LABELS:
            raise ActivityModelError(f'sense_labels must be one of {SENSE_LABELS}, not {self.sense_labels!r}')
        if self.backend not in BACKENDS:
            raise ActivityModelError(f'backend must be one of {BACKENDS}, not {self.backend!r}')
        classifier = self.classifier if self.classifier is not None else TrackClassifier()
        with blas_limit(self.blas_threads):
            self.track_features_ = classifier.features(tracks)
            self.track_classes_ = classifier.classify_features(self.track_features_)
            moving = [t for t, c in zip(tracks, self.track_classes_) if c == TrackClass.MOVING]
            if not moving:
                raise ActivityModelError(f'no moving track among {len(tracks)} tracks')
            self.moving_tracks_ = moving
            self.clustering_ = BidirectionalClustering(self.distance_const).fit(moving)
            self.clusters_ = self.clustering_.labels_
            X, targets = training_tuples(moving, self.clusters_)
            self.n_tuples_ = len(X)
        return [(X, targets[target], self._gp_kwargs(target)) for target in GP_TARGETS]

    # ---- outputs ---------------------------------------------------------------------------------
    def predict_layers(self, geometry: GridGeometry) -> GridMap:
        """The activity layers (:data:`ACTIVITY_LAYERS`) on ``geometry`` (in the tracks' frame)."""
        start = time.perf_counter()
        results = self._map_gps(predict_gp, [(self.gps_[target], geometry) for target in GP_TARGETS])
        return self._layers(geometry, results, start)

    def _layers(self, geometry: GridGeometry, results: Sequence[tuple[np.ndarray, np.ndarray]],
                start: float) -> GridMap:
        """The layers from each GP's ``(mean, var)`` on ``geometry``; ``predict_seconds_`` since ``start``."""
        with blas_limit(self.blas_threads):
            grid = GridMap(geometry)
            for target, (mean, var) in zip(GP_TARGETS, results):
                grid[f'{target}_mean'] = mean
                grid[f'{target}_var'] = var
            direction, spread = projected_normal_direction(grid['vx_mean'], grid['vy_mean'],
                                                           grid['vx_var'], grid['vy_var'])
            grid['direction_mean'] = direction
            grid['direction_var'] = spread
            grid['track_count'] = track_counts(self.moving_tracks_, geometry)
            grid['observed'] = self._observed({f'{t}_var': grid[f'{t}_var'] for t in GP_TARGETS})
            grid['p_a_mean'], grid['p_a_var'] = self.travel_sense_.predict_grid(geometry)
        self.predict_seconds_ = time.perf_counter() - start
        return GridMap(geometry, {name: grid[name] for name in ACTIVITY_LAYERS})

    def _observed(self, layers: Mapping[str, np.ndarray]) -> np.ndarray:
        """1 where every GP's posterior variance is below ``observed_var_ratio`` x its prior."""
        observed = np.ones(np.shape(layers['speed_var']), dtype=bool)
        for target in GP_TARGETS:
            prior = self.gps_[target].hyperparameters_.signal_std ** 2
            observed &= np.asarray(layers[f'{target}_var']) < self.observed_var_ratio * prior
        return observed.astype(np.float32)

    def predict_points(self, xy: np.ndarray) -> dict[str, np.ndarray]:
        """GP means and latent variances (``<target>_mean``, ``<target>_var``), the direction
        (``direction_mean``, ``direction_var``), ``observed``, the travel sense (``p_a_mean``,
        ``p_a_var``), the signed ``dominant_direction`` (NaN where the flow is not one-way) and the
        local velocity spread (``spread_xx``, ``spread_xy``, ``spread_yy``, (m/s)^2) at positions
        ``xy`` (n, 2) in ``map``."""
        out: dict[str, np.ndarray] = {}
        with blas_limit(self.blas_threads):
            for target in GP_TARGETS:
                mean, var = self.gps_[target].predict(xy)
                out[f'{target}_mean'] = mean
                out[f'{target}_var'] = var
        out['direction_mean'], out['direction_var'] = projected_normal_direction(
            out['vx_mean'], out['vy_mean'], out['vx_var'], out['vy_var'])
        out['observed'] = self._observed(out)
        out['p_a_mean'], out['p_a_var'] = self.travel_sense_.predict(xy)
        out['dominant_direction'] = dominant_direction(out['direction_mean'], out['p_a_mean'])
        spread = self.velocity_spread_.predict(xy)
        out['spread_xx'], out['spread_xy'], out['spread_yy'] = spread[:, 0], spread[:, 1], spread[:, 2]
        return out

    def velocity_logpdf(self, xy: np.ndarray, v: np.ndarray,
                        predicted: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Log density (per (m/s)^2) of velocities ``v`` (n, 2) at positions ``xy`` (n, 2) in ``map``:
        ``p_A N(mu, S) + (1 - p_A) N(-mu, S)`` with ``mu`` the velocity GPs' means and ``S`` their
        latent variances plus the local spread. ``predicted``: :meth:`predict_points` of ``xy``, if known."""
        p = self.predict_points(xy) if predicted is None else predicted
        cov = np.column_stack([p['spread_xx'] + p['vx_var'], p['spread_xy'], p['spread_yy'] + p['vy_var']])
        return weighted_bidirectional_logpdf_cov(v, np.column_stack([p['vx_mean'], p['vy_mean']]), cov, p['p_a_mean'])

    def summary(self) -> dict[str, Any]:
        """Counts, cluster sizes, tuples, hyperparameters and learning time (docs/interfaces.md)."""
        classes = np.asarray(self.track_classes_)
        return {
            'tracks_total': int(len(classes)),
            'moving': int(np.sum(classes == TrackClass.MOVING)),
            'static': int(np.sum(classes == TrackClass.STATIC)),
            'noisy': int(np.sum(classes == TrackClass.NOISY)),
            'cluster_a': int(np.sum(self.clusters_ == CLUSTER_A)),
            'cluster_b': int(np.sum(self.clusters_ == CLUSTER_B)),
            'tuples': int(self.n_tuples_),
            'hyperparameters': {t: self.gps_[t].hyperparameters_.as_dict() for t in GP_TARGETS},
            'travel_sense_bandwidth': float(self.travel_sense_.bandwidth_),
            'learn_seconds': float(self.fit_seconds_ + getattr(self, 'predict_seconds_', 0.0)),
        }

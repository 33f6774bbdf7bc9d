"""Calibrated person scores of the laser detector: Platt scaling per hypothesis kind.

A person hypothesis of the 2D leg detector is one of three kinds:

* ``KIND_PAIR``: two leg clusters at most ``max_leg_separation`` apart; its raw score is the
  log-odds of ``sqrt(p1 p2)`` (p: leg probabilities of the tree ensemble);
* ``KIND_SINGLE_NARROW``: one cluster no wider than ``wide_cluster_width`` (one leg seen, the
  other occluded or lost); raw score: the log-odds of its leg probability;
* ``KIND_SINGLE_WIDE``: one cluster wider than that (both legs merged into one cluster).

The leg probabilities are learned on indoor leg clusters, not on people outdoors, so each kind
gets its own Platt scaling ``q = sigmoid(a_k * raw + b_k)``, fitted on real labelled people
(:mod:`pedsem_ros.perception.calibrate_detector`): q estimates the probability that the
hypothesis lies within the match radius of a person. The published score is q shifted in
log-odds by ``f1_log_odds``, the log-odds of the threshold on q with the best F1 on the
calibration data, so that **0.5 is the best-F1 operating point**:
``score = sigmoid(a_k * raw + b_k - f1_log_odds)``. (For a calibrated q the best-F1 threshold is
F1*/2, not 0.5: Lipton et al., ECML 2014; ``q = sigmoid(logit(score) + f1_log_odds)`` gives q back.)

Every mapping is monotone increasing in the raw score (a fitted slope must be positive) and
lies in [0, 1]. The calibration is stored in the model file as plain numbers (``"calibration"``
of :mod:`pedsem_ros.perception.leg_classifier`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.special import expit, log_expit

KIND_PAIR = 0
KIND_SINGLE_NARROW = 1
KIND_SINGLE_WIDE = 2
KIND_NAMES: tuple[str, ...] = ('pair', 'single_narrow', 'single_wide')

#: Widest single leg, m: the thigh, the widest part of a leg at leg-laser height (0.3-0.6 m above
#: the ground), is about 0.55 m round on an adult, 0.18 m across; a wider cluster holds two legs.
DEFAULT_WIDE_CLUSTER_WIDTH = 0.2

CALIBRATION_FORMAT = 'pedsem_ros.person_score_platt'


class CalibrationError(ValueError):
    """A calibration that cannot be fitted or read (one class only, a non-increasing fit, bad numbers)."""


class PlattCalibrator:
    """Platt scaling: ``P(y=1 | s) = sigmoid(coef_ * s + intercept_)`` for a raw score s.

    Fitted by Newton's method on the log-loss (Cholesky solves of the 2 x 2 Hessian, log-space
    loss) with Platt's smoothed targets ``(N+ + 1) / (N+ + 2)`` and ``1 / (N- + 2)``, which keep
    separable data from driving the slope to infinity (Platt 1999). ``fit`` sets ``coef_``,
    ``intercept_``, ``n_iter_`` and ``loss_`` (mean log-loss, nats).
    """

    def __init__(self, *, max_iter: int = 100, tol: float = 1e-10, smooth_targets: bool = True) -> None:
        self.max_iter = max_iter
        self.tol = tol
        self.smooth_targets = smooth_targets

    def fit(self, scores: np.ndarray, labels: np.ndarray) -> PlattCalibrator:
        """Fit on raw scores (N,) and labels 0/1 (N,); raises CalibrationError without both classes."""
        s = np.asarray(scores, dtype=np.float64).ravel()
        y = np.asarray(labels).ravel()
        if s.shape != y.shape or s.size == 0 or not np.all(np.isfinite(s)):
            raise CalibrationError('scores must be finite and one per label')
        pos = y == 1
        n_pos, n_neg = int(pos.sum()), int((~pos).sum())
        if n_pos == 0 or n_neg == 0:
            raise CalibrationError(f'Platt scaling needs both classes (got {n_pos} positives, {n_neg} negatives)')
        if self.smooth_targets:
            t = np.where(pos, (n_pos + 1.0) / (n_pos + 2.0), 1.0 / (n_neg + 2.0))
        else:
            t = pos.astype(np.float64)
        x = np.column_stack((s, np.ones_like(s)))
        # Start from the prior log-odds with a unit slope (Platt's choice of intercept).
        w = np.array([0.0, np.log((n_pos + 1.0) / (n_neg + 1.0))])
        loss = self._loss(x @ w, t)
        self.n_iter_ = 0
        for it in range(1, self.max_iter + 1):
            z = x @ w
            p = expit(z)
            grad = x.T @ (p - t)
            hess = (x * (p * (1.0 - p))[:, None]).T @ x + 1e-12 * np.eye(2)
            step = cho_solve(cho_factor(hess), grad)
            # Backtracking: the log-loss is convex, halving always ends with a decrease.
            lam, new = 1.0, np.inf
            while lam > 1e-10:
                new = self._loss(x @ (w - lam * step), t)
                if new <= loss:
                    break
                lam *= 0.5
            self.n_iter_ = it
            if not new <= loss:  # no step decreases the loss: at the minimum to rounding
                break
            w = w - lam * step
            improvement, loss = loss - new, new
            if improvement <= self.tol * max(1.0, abs(loss)):
                break
        self.coef_ = float(w[0])
        self.intercept_ = float(w[1])
        self.loss_ = float(loss) / s.size
        return self

    @staticmethod
    def _loss(z: np.ndarray, t: np.ndarray) -> float:
        """Summed log-loss of log-odds z against targets t, in log space (no log(0))."""
        return float(-(t * log_expit(z) + (1.0 - t) * log_expit(-z)).sum())

    def decision_function(self, scores: np.ndarray) -> np.ndarray:
        """Calibrated log-odds of raw scores."""
        return self.coef_ * np.asarray(scores, dtype=np.float64) + self.intercept_

    def predict_proba(self, scores: np.ndarray) -> np.ndarray:
        """Calibrated probabilities in [0, 1] of raw scores."""
        return expit(self.decision_function(scores))


def pair_log_odds(log_p1: np.ndarray, log_p2: np.ndarray) -> np.ndarray:
    """Log-odds of ``sqrt(p1 p2)`` from the log-probabilities of two legs (stable near 0 and 1)."""
    log_s = 0.5 * (np.asarray(log_p1, dtype=np.float64) + np.asarray(log_p2, dtype=np.float64))
    log_s = np.minimum(log_s, -1e-15)  # s < 1
    return log_s - np.log(-np.expm1(log_s))


@dataclass(frozen=True)
class PersonScoreCalibration:
    """Per-kind Platt scaling of person hypotheses and the best-F1 shift (see the module docstring).

    slope, intercept: (3,) per kind (``KIND_NAMES`` order), slope > 0; f1_log_odds: log-odds of
    the best-F1 threshold of the calibrated probability; wide_cluster_width: m, singles wider
    than this are ``KIND_SINGLE_WIDE``; info: what it was fitted on (counts, split, figures).
    """

    slope: tuple[float, float, float]
    intercept: tuple[float, float, float]
    f1_log_odds: float = 0.0
    wide_cluster_width: float = DEFAULT_WIDE_CLUSTER_WIDTH
    info: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        values = (*self.slope, *self.intercept, self.f1_log_odds, self.wide_cluster_width)
        if len(self.slope) != len(KIND_NAMES) or len(self.intercept) != len(KIND_NAMES):
            raise CalibrationError(f'slope and intercept need one value per kind {KIND_NAMES}')
        if not all(np.isfinite(v) for v in values):
            raise CalibrationError('calibration numbers must be finite')
        if not all(a > 0.0 for a in self.slope):
            raise CalibrationError(f'calibration slopes must be > 0 (monotone scores), got {list(self.slope)}')
        if not self.wide_cluster_width > 0.0:
            raise CalibrationError('wide_cluster_width must be > 0')

    def kind_of_single(self, width: np.ndarray) -> np.ndarray:
        """Kind of single-cluster hypotheses of the given widths (m)."""
        return np.where(np.asarray(width) > self.wide_cluster_width, KIND_SINGLE_WIDE, KIND_SINGLE_NARROW)

    def log_odds(self, kind: np.ndarray, raw: np.ndarray) -> np.ndarray:
        """Calibrated log-odds (before the best-F1 shift) of raw log-odds of the given kinds."""
        kind = np.asarray(kind, dtype=np.int64)
        return np.asarray(self.slope)[kind] * np.asarray(raw, dtype=np.float64) + np.asarray(self.intercept)[kind]

    def probability(self, kind: np.ndarray, raw: np.ndarray) -> np.ndarray:
        """Calibrated probability that a hypothesis is a person (within the match radius)."""
        return expit(self.log_odds(kind, raw))

    def score(self, kind: np.ndarray, raw: np.ndarray) -> np.ndarray:
        """Published score in [0, 1]: 0.5 at the best-F1 threshold of the calibration data."""
        return expit(self.log_odds(kind, raw) - self.f1_log_odds)

    def to_dict(self) -> dict[str, Any]:
        """Plain-number dictionary (the model file's ``"calibration"``)."""
        return {'format': CALIBRATION_FORMAT, 'kinds': list(KIND_NAMES),
                'slope': [float(v) for v in self.slope], 'intercept': [float(v) for v in self.intercept],
                'f1_log_odds': float(self.f1_log_odds), 'wide_cluster_width': float(self.wide_cluster_width),
                'info': dict(self.info or {})}

    @classmethod
    def from_dict(cls, data: Any) -> PersonScoreCalibration:
        """Read :meth:`to_dict`'s layout; raises CalibrationError on anything else."""
        if not isinstance(data, dict) or data.get('format') != CALIBRATION_FORMAT:
            raise CalibrationError(f'calibration is not a {CALIBRATION_FORMAT} block')
        if list(data.get('kinds', [])) != list(KIND_NAMES):
            raise CalibrationError(f"calibration kinds {data.get('kinds')} are not {list(KIND_NAMES)}")
        try:
            return cls(slope=tuple(float(v) for v in data['slope']),
                       intercept=tuple(float(v) for v in data['intercept']),
                       f1_log_odds=float(data['f1_log_odds']),
                       wide_cluster_width=float(data['wide_cluster_width']),
                       info=dict(data.get('info', {})))
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, CalibrationError):
                raise
            raise CalibrationError(f'malformed calibration: {err}') from err


__all__ = ['KIND_PAIR', 'KIND_SINGLE_NARROW', 'KIND_SINGLE_WIDE', 'KIND_NAMES', 'DEFAULT_WIDE_CLUSTER_WIDTH',
           'CalibrationError', 'PlattCalibrator', 'PersonScoreCalibration', 'pair_log_odds']

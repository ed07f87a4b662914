"""The error model of the robust filter: its parameters and the tail test of its errors.

Rates (misread r, miss q, spurious s) are floored at ``RATE_FLOOR`` in the filter, so that
the clean model stays a finite likelihood. The failure test: the data are impossible when
the best hypothesis needs ``errors`` = missed + misread + unmatched detections and
``P(Poisson(expected) >= errors) < fail_p``, with ``expected = q*crossings + r*matched +
spurious rate * path``.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

# Rates are floored so that the clean model (0, 0, 0) stays a finite likelihood: one
# contradiction then costs ~20 nats, far below any alpha, which is elimination.
RATE_FLOOR = 1e-9


@dataclass(frozen=True)
class RobustParams:
    """Error model and decision rule of the robust filter.

    misread: probability that a detected mark reports another colour (uniform among the
    others). miss: probability that a mark passing a sensor is not detected. spurious:
    fraction of detections that are not a mark at all (any sensor, any colour, anywhere).
    odometry_sigma_rel: relative standard deviation of the travel (drum radius error).
    event_sigma: standard deviation of the position of a detection, m. alpha: a length is
    declared when the posterior of the best hypothesis is at least 1 - alpha.
    prior_length / prior_sigma: warm start (length at travel 0 saved before a restart);
    prior_outlier is the probability that this prior is wrong (the cable moved while
    off), so the prior is a Gaussian mixed with a uniform: it can favour a length by a
    bounded ratio only, the events must fit it and bring the rest. Given a wrong prior the
    wrong declarations are bounded by ``prior_confirm`` (None: not checked): the events alone
    (flat prior) must give the hypothesis 1 - prior_confirm. At least
    ``prior_min_matches`` detections must be matched with their colour.
    grid_step: spacing of the initial-length grid, m. prune: hypotheses more than this
    many nats below the best are dropped. length_min / length_max: what is known of the
    initial length (default the physical range 0..rho_max). fail_p: the data are declared
    impossible (``failed``) when the best hypothesis needs more errors than its model allows at
    this tail probability.
    """

    misread: float = 0.05
    miss: float = 0.05
    spurious: float = 0.01
    odometry_sigma_rel: float = 0.01
    alpha: float = 1e-6
    prior_length: float | None = None
    prior_sigma: float | None = None
    prior_outlier: float = 0.01
    prior_min_matches: int = 1
    prior_confirm: float | None = 1e-4
    event_sigma: float = 0.005
    grid_step: float = 0.01
    prune: float = 50.0
    fail_p: float = 1e-9
    length_min: float | None = None
    length_max: float | None = None

    def __post_init__(self) -> None:
        for name in ('misread', 'miss', 'spurious'):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f'{name} must be in [0, 1) (got {value!r})')
        if not 0.0 < self.alpha < 1.0:
            raise ValueError(f'alpha must be in (0, 1) (got {self.alpha!r})')
        for name in ('odometry_sigma_rel',):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'{name} must be >= 0')
        for name in ('event_sigma', 'grid_step', 'prune'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'{name} must be positive')
        if (self.prior_length is None) != (self.prior_sigma is None):
            raise ValueError('give both prior_length and prior_sigma, or neither')
        if self.prior_sigma is not None and not self.prior_sigma > 0:
            raise ValueError('prior_sigma must be positive')
        if self.prior_length is not None and not math.isfinite(self.prior_length):
            raise ValueError('prior_length must be finite')
        if not 0.0 < self.prior_outlier < 1.0:
            raise ValueError('prior_outlier must be in (0, 1)')
        if self.prior_confirm is not None and not 0.0 < self.prior_confirm < 1.0:
            raise ValueError('prior_confirm must be in (0, 1) or None')
        if int(self.prior_min_matches) != self.prior_min_matches or self.prior_min_matches < 1:
            raise ValueError('prior_min_matches must be an integer >= 1')
        if (self.length_min is not None and self.length_max is not None
                and not self.length_min < self.length_max):
            raise ValueError('length_min must be below length_max')

    @classmethod
    def clean(cls, **kwargs: float) -> 'RobustParams':
        """The error-free model (rates floored at 1e-9): behaves like elimination."""
        return cls(misread=0.0, miss=0.0, spurious=0.0, **kwargs)  # type: ignore[arg-type]


def poisson_tail(k: float, mean: float) -> float:
    """P(X >= k) for X ~ Poisson(mean), accurate far into the tail."""
    if k <= 0:
        return 1.0
    if mean <= 0:
        return 0.0
    k_int = int(math.ceil(k))

    def term(j: int) -> float:
        return math.exp(-mean + j * math.log(mean) - math.lgamma(j + 1))

    if k_int > mean:
        # Upper tail summed directly (terms fall off quickly beyond the mean).
        total = 0.0
        for j in range(k_int, k_int + 400):
            t = term(j)
            total += t
            if t < total * 1e-16:
                break
        return min(1.0, total)
    return max(0.0, 1.0 - sum(term(j) for j in range(k_int)))

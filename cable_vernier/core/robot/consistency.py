"""Do the cables agree? The chi-square test over the residuals of the forward kinematics,
and which winch disagrees where the redundancy allows it to be told.

With m cables fitted and n degrees of freedom the redundancy is r = m - n. At the solution
the residuals r_i = L_i - l_i have the covariance Q = S - J C J' (S = diag(sigma_i^2), C the
pose covariance), so

    chi2 = sum (r_i / sigma_i)^2  ~ chi-square(r)     w_i = r_i / sqrt(Q_ii) ~ N(0, 1)

when every length is right. The test fails when chi2 exceeds the (1 - alpha) quantile. A
single wrong length on cable j (Baarda's outlier model) is estimated as r_j sigma_j^2 / Q_jj;
leaving cable j out lowers chi2 by exactly w_j^2 (linearized). The winch is named when
leaving it out, and it only, makes the other cables consistent: that needs r >= 2. With
r = 1 leaving any cable out leaves nothing to test, so a fault is detected, not located.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
import math

import numpy as np

from cable_vernier.core.robot.kinematics import ForwardResult


def chi2_sf(x: float, dof: int) -> float:
    """P(X > x) for X ~ chi-square(dof): the regularized upper incomplete gamma Q(k/2, x/2)."""
    if x <= 0.0:
        return 1.0
    a, z = 0.5 * dof, 0.5 * x
    if z < a + 1.0:        # series of the lower function P
        term = total = 1.0 / a
        n = a
        for _ in range(1000):
            n += 1.0
            term *= z / n
            total += term
            if abs(term) < abs(total) * 1e-15:
                break
        return max(0.0, 1.0 - total * math.exp(-z + a * math.log(z) - math.lgamma(a)))
    # continued fraction of Q (modified Lentz)
    tiny = 1e-300
    b = z + 1.0 - a
    c = 1.0 / tiny
    d = 1.0 / b
    h = d
    for i in range(1, 1000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return min(1.0, math.exp(-z + a * math.log(z) - math.lgamma(a)) * h)


@lru_cache(maxsize=256)
def chi2_threshold(dof: int, alpha: float) -> float:
    """The x with P(X > x) = alpha, X ~ chi-square(dof) (bisection)."""
    lo, hi = 0.0, max(10.0, 10.0 * dof)
    while chi2_sf(hi, dof) > alpha:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if chi2_sf(mid, dof) > alpha:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Consistency:
    """The test over one forward-kinematics solution."""

    tested: bool                    # False: no redundancy (or no pose)
    consistent: bool                # True when not tested
    message: str
    chi2: float = 0.0
    dof: int = 0
    p_value: float = 1.0
    normalized: dict[int, float] = field(default_factory=dict)   # cable index -> w_i
    suspect: int | None = None      # cable index named (redundancy >= 2 only)
    offset: float | None = None     # m, the suspect's estimated error (its length - truth)
    worst: int | None = None        # cable of the largest |w_i|

    @property
    def worst_normalized(self) -> float:
        return max((abs(v) for v in self.normalized.values()), default=0.0)


def test(fk: ForwardResult, alpha: float = 1e-4, names: list[str] | None = None) -> Consistency:
    """The chi-square test over ``fk``'s residuals at false-alarm probability ``alpha``."""
    label = (lambda i: names[i]) if names is not None else (lambda i: f'cable {i}')
    if not fk.determined:
        return Consistency(False, True, f'not tested: {fk.reason}')
    dof = fk.redundancy
    if dof <= 0:
        return Consistency(False, True, 'not tested: no redundant cable')
    r, s, j = fk.residuals, fk.sigmas, fk.jacobian
    q = s ** 2 - np.einsum('ij,jk,ik->i', j, fk.covariance, j)
    q = np.maximum(q, 1e-18)
    w = r / np.sqrt(q)
    chi2 = float(np.sum((r / s) ** 2))
    p = chi2_sf(chi2, dof)
    normalized = {fk.used[k]: float(w[k]) for k in range(len(w))}
    worst_k = int(np.argmax(np.abs(w)))
    worst = fk.used[worst_k]
    threshold = chi2_threshold(dof, alpha)
    if chi2 <= threshold:
        return Consistency(True, True, f'consistent: chi2 {chi2:.1f} over {dof} redundant',
                           chi2, dof, p, normalized, worst=worst)
    if dof < 2:
        return Consistency(True, False, f'inconsistent: chi2 {chi2:.1f} > {threshold:.1f}; '
                           'one redundant cable: a fault is detected but cannot be located',
                           chi2, dof, p, normalized, worst=worst)
    rest = chi2_threshold(dof - 1, alpha)
    explains = [k for k in range(len(w)) if chi2 - w[k] ** 2 <= rest]
    if len(explains) == 1:
        k = explains[0]
        offset = float(r[k] * s[k] ** 2 / q[k])
        return Consistency(True, False, f'inconsistent: {label(fk.used[k])} is off by '
                           f'{offset * 1000:+.1f} mm (chi2 {chi2:.1f} > {threshold:.1f})',
                           chi2, dof, p, normalized, fk.used[k], offset, worst)
    why = ('no single cable explains it' if not explains else
           'the cables ' + ', '.join(label(fk.used[k]) for k in explains)
           + ' would each explain it')
    return Consistency(True, False, f'inconsistent: chi2 {chi2:.1f} > {threshold:.1f}; '
                       f'the faulty winch is not determined ({why})',
                       chi2, dof, p, normalized, worst=worst)


class ConsistencyWatch:
    """Flags from a stream of tests: a flag is raised once the test has failed over
    ``persistence`` s of stamps (a single noisy sample does not flag), and cleared once it
    has passed over ``release`` s."""

    def __init__(self, persistence: float = 0.05, release: float = 1.0) -> None:
        self.persistence = persistence
        self.release = release
        self.flagged = False
        self.failing_since: float | None = None
        self.passing_since: float | None = None
        self.last: Consistency | None = None
        self.named: int | None = None      # the last cable named while flagged
        self.flags = 0

    def update(self, stamp: float, result: Consistency) -> bool:
        """Feed one test; True when the flag was just raised."""
        self.last = result
        raised = False
        if not result.tested:
            return False
        if not result.consistent:
            self.passing_since = None
            if self.failing_since is None:
                self.failing_since = stamp
            if not self.flagged and stamp - self.failing_since >= self.persistence:
                self.flagged = raised = True
                self.flags += 1
            if self.flagged and result.suspect is not None:
                self.named = result.suspect
        else:
            self.failing_since = None
            if self.passing_since is None:
                self.passing_since = stamp
            if self.flagged and stamp - self.passing_since >= self.release:
                self.flagged = False
                self.named = None
        return raised

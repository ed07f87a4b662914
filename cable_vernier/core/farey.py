"""Farey analysis of the sensor events (paper section 5.1, theorems 1 and 2).

What is predicted, and why it is provable
-----------------------------------------
Write an event of eq. (4) as the lattice point (a, b) = (K - k1, k - 1) of the rectangle
R = [0, K-1] x [0, kmax-1], with length rho = a*dc + b*dm (+ a constant offset; only rho > 0
counts). Two successive distinct event lengths rho < rho' realised by (a, b) and
(a + A, b + B) differ by

    Δρ = A*dc + B*dm > 0,   |A| <= K - 1,   |B| <= kmax - 1,

i.e. Δρ = |Δk1*dc - Δk*dm| with Δk1 = -A marks and Δk = B sensors between the two events
(the paper's ratio p1/q1 = |Δk1|/|Δk| compared with dm/dc = p/q in eq. (5)). Two necessary
conditions make the prediction much sharper than "every |A*dc + B*dm|":

1. Box condition. Every lattice point (a + A', b + B') with A' between 0 and A and B'
   between 0 and B lies in R too (R is an axis-aligned box containing both ends), so if
   some such (A', B') has 0 < A'*dc + B'*dm < Δρ there is an event strictly between rho and
   rho' and they were not successive. A step vector (A, B) is kept only if no point of its
   own box lies strictly between 0 and Δρ. This is where Farey sequences come in: the
   vectors that survive are the Farey neighbours of dm/dc (theorem 1: |q1*p - p1*q| = 1
   for the closest fractions of order kmax - 1) and the mediants built from them
   (theorem 2); every non-primitive or "overshooting" vector has a smaller one in its box.
2. Bound. For any event that is not the highest there is another one at most
   max(dm, dc - (kmax-1)*dm) above it (the same mark at the next sensor, or the next mark
   at a lower sensor), so Δρ <= dm whenever dc <= kmax*dm, as the paper states.

``predict_deltas`` returns every Δρ with at least one step vector passing both conditions.
Hence: every Δρ of the event table is in the prediction (tested for random geometries),
and the smallest predicted value always occurs (it is the smallest nonzero |A*dc + B*dm|
over the ranges, whose box cannot hold a smaller one). Larger predicted values may not
occur at all, because whether a vector is a step also depends on where in R it starts;
``check_prediction`` reports those. Only the event table tells how often each occurs.

For the paper's dm 2.4, dc 2, 29 marks, 6 sensors the prediction is 0.4, 0.8, 1.2, 1.6, 2
(as in the paper) plus 2.4 = dm, which is possible in principle (the paper says "always")
but does not occur in this configuration. For dm 1.3 (11 sensors) it is 0.1, 0.4, 0.5,
0.6, 0.7, 1.3, exactly the observed set; the paper's list for that case also has 0.8, 0.9,
1, 1.1, which the box condition rules out, and lacks 0.5 and 1.3, which occur.

All arithmetic is exact: lengths are converted to integer ticks of a common denominator.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
import logging
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cable_vernier.core.events import EventTable

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class StepVector:
    """From the lower event (k1, k) to the upper (k1 + marks, k + sensors)."""

    marks: int      # Δk1 (mark numbers; mark K is nearest the platform)
    sensors: int    # Δk

    @property
    def ratio(self) -> Fraction | None:
        """The paper's p1/q1 = |Δk1| / |Δk| (None when no sensor change)."""
        if self.sensors == 0:
            return None
        return Fraction(abs(self.marks), abs(self.sensors))


@dataclass(frozen=True)
class PredictedDelta:
    """One possible Δρ and the step vectors that can produce it."""

    value: Fraction
    vectors: tuple[StepVector, ...]


@dataclass(frozen=True)
class FareyCheck:
    """The prediction compared with an event table."""

    predicted: tuple[Fraction, ...]
    observed: tuple[Fraction, ...]
    missing: tuple[Fraction, ...]       # predicted, not in the table (possible, not realised)
    unexpected: tuple[Fraction, ...]    # in the table, not predicted: must stay empty

    @property
    def ok(self) -> bool:
        return not self.unexpected


def _ticks(*values: Fraction) -> tuple[int, list[int]]:
    scale = 1
    for v in values:
        scale = scale * v.denominator // math.gcd(scale, v.denominator)
    return scale, [int(v * scale) for v in values]


def step_bound(dc: Fraction, dm: Fraction, sensors: int) -> Fraction:
    """Largest possible Δρ between successive events: max(dm, dc - (kmax - 1)*dm)."""
    dc, dm = Fraction(dc), Fraction(dm)
    if sensors < 2:
        return dc
    return max(dm, dc - (sensors - 1) * dm)


def _box_has_smaller(big_a: int, big_b: int, value: int, dc_t: int, dm_t: int) -> bool:
    """True when some (A', B') of the box spanned by (0, 0) and (A, B) has 0 < v' < value."""
    a_lo, a_hi = min(0, big_a), max(0, big_a)
    b_lo, b_hi = min(0, big_b), max(0, big_b)
    for b in range(b_lo, b_hi + 1):
        base = b * dm_t
        # Smallest A' in [a_lo, a_hi] with base + A'*dc_t > 0.
        need = -base // dc_t + 1
        a = max(a_lo, need)
        if a <= a_hi and base + a * dc_t < value:
            return True
    return False


def farey_steps(dc: Fraction, dm: Fraction, sensors: int, marks: int) -> list[PredictedDelta]:
    """Every Δρ allowed by the box condition and the bound, ascending, with its vectors."""
    dc, dm = Fraction(dc), Fraction(dm)
    if dc <= 0 or dm <= 0:
        raise ValueError('dc and dm must be positive')
    if sensors < 1 or marks < 1:
        raise ValueError('sensors and marks must be at least 1')
    scale, (dc_t, dm_t) = _ticks(dc, dm)
    bound_t = int(step_bound(dc, dm, sensors) * scale)
    found: dict[int, list[StepVector]] = {}
    for big_b in range(-(sensors - 1), sensors):
        base = big_b * dm_t
        # A with 0 < A*dc + B*dm <= bound, |A| <= K - 1.
        a_first = max(-(marks - 1), -base // dc_t + 1)
        a_last = min(marks - 1, (bound_t - base) // dc_t)
        for big_a in range(a_first, a_last + 1):
            value = big_a * dc_t + base
            if not _box_has_smaller(big_a, big_b, value, dc_t, dm_t):
                found.setdefault(value, []).append(StepVector(-big_a, big_b))
    return [PredictedDelta(Fraction(v, scale), tuple(found[v])) for v in sorted(found)]


def predict_deltas(dc: Fraction, dm: Fraction, sensors: int, marks: int) -> list[Fraction]:
    """The possible Δρ values of a configuration, ascending (see the module docstring)."""
    return [p.value for p in farey_steps(dc, dm, sensors, marks)]


def farey_neighbours(x: Fraction, order: int) -> tuple[Fraction, Fraction]:
    """The closest fractions below and above ``x`` with denominator at most ``order``.

    Theorem 1: when x = p/q is itself of order <= ``order`` they satisfy
    q*p1 - p*q1 = +-1, so the smallest nonzero Δρ is dc/q (coincident events exist).
    """
    x = Fraction(x)
    if order < 1:
        raise ValueError('order must be at least 1')
    lower = Fraction(math.ceil(x) - 1)
    upper = Fraction(math.floor(x) + 1)
    for q in range(1, order + 1):
        lower = max(lower, Fraction(math.ceil(x * q) - 1, q))
        upper = min(upper, Fraction(math.floor(x * q) + 1, q))
    return lower, upper


def check_prediction(table: 'EventTable') -> FareyCheck:
    """Compare ``predict_deltas`` with the Δρ of an event table."""
    predicted = tuple(predict_deltas(table.dc, table.dm, table.sensors, table.marks))
    observed = tuple(d.value for d in table.deltas())
    missing = tuple(v for v in predicted if v not in set(observed))
    unexpected = tuple(v for v in observed if v not in set(predicted))
    if unexpected:
        log.error('Farey prediction misses observed steps %s', [str(v) for v in unexpected])
    return FareyCheck(predicted, observed, missing, unexpected)

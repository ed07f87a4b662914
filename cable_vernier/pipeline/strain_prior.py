"""``strain_prior`` messages -> the estimator, for the live node and bag replay alike.

cdpr_monitor publishes each winch's predicted strain as a JointState (position [strain],
effort [its sigma], stamped with the lengths it was predicted from; doc/robot.md). What a
prediction changes depends on the inputs processed after it, so it is not given to the
estimator when it arrives (a moment that replay cannot know) but by stamp: held
(``StrainPriorGate``) until the winch's next input stamped more than ``STRAIN_PRIOR_DELAY``
after it, and given just before that input is processed. The prediction comes after the
lengths it is from (the monitor needs them from every winch), a few milliseconds of
stamps on one host; the delay leaves room for that, so which inputs a prediction precedes
is a matter of stamps only, the same live and in replay (``cable_vernier.bag.strain_priors``).
A prediction that comes later than that (``late_strain_priors``) is given at once, as it
comes; replay then gives it where the bag has it, which may be some inputs off.

What the delay costs: the length follows the prediction 0.1 s of stamps later, i.e. misses
the strain's change over 0.1 s: 1e-6 of a load cycle of 30 s (strain 1e-4 peak to peak on
a 20 m cable and path: 0.02 mm). No rclpy here.
"""
from __future__ import annotations

from collections import deque
import math
from typing import Any, Sequence

from cable_vernier.pipeline.conversions import stamp_seconds

COUNTERS = ('strain_priors', 'bad_strain_priors', 'late_strain_priors')
STRAIN_PRIOR_DELAY = 0.1     # s of stamps between a prediction and the inputs it precedes


def strain_prior_values(sec: Any, nanosec: Any, position: Sequence[float],
                        effort: Sequence[float]) -> tuple[float, float, float] | str:
    """(stamp s, strain, sigma) of a strain_prior's fields, or why it cannot be used."""
    if not len(position) or not len(effort):
        return 'strain_prior without position or effort'
    return stamp_seconds(sec, nanosec), float(position[0]), float(effort[0])


def strain_prior_of(msg: Any) -> tuple[float, float, float] | str:
    """``strain_prior_values`` of a JointState (rclpy's or rosbags')."""
    stamp = msg.header.stamp
    return strain_prior_values(stamp.sec, stamp.nanosec, msg.position, msg.effort)


def apply_strain_prior(estimator: Any, values: tuple[float, float, float] | str,
                       counters: dict[str, int]) -> bool:
    """Give one strain_prior to the estimator; counted in ``counters``: a message refused
    here or by the estimator (not finite, not after the last one) is a bad one."""
    if isinstance(values, str) or not estimator.set_strain_prior(*values):
        counters['bad_strain_priors'] = counters.get('bad_strain_priors', 0) + 1
        return False
    counters['strain_priors'] = counters.get('strain_priors', 0) + 1
    return True


class StrainPriorGate:
    """The winch's predictions, each held until an input stamped more than ``delay`` after
    it is processed (``WinchPipeline.run`` calls ``release`` before each input whose stamp
    is past ``due``)."""

    __slots__ = ('estimator', 'counters', 'delay', 'held', 'due')

    def __init__(self, estimator: Any, counters: dict[str, int],
                 delay: float = STRAIN_PRIOR_DELAY) -> None:
        self.estimator = estimator
        self.counters = counters
        self.delay = delay
        self.held: deque = deque()
        self.due = math.inf          # release before an input stamped after this

    def add(self, values: tuple[float, float, float] | str, last_input: float | None) -> None:
        """One prediction as it arrives; ``last_input``: the stamp of the newest input
        processed (None: none yet)."""
        counters = self.counters
        for key in COUNTERS:          # (counted only where predictions come)
            counters.setdefault(key, 0)
        if isinstance(values, str) or not math.isfinite(values[0]):
            apply_strain_prior(self.estimator, values, counters)
        elif last_input is not None and last_input > values[0] + self.delay and \
                not self.held:
            counters['late_strain_priors'] += 1
            apply_strain_prior(self.estimator, values, counters)
        else:
            self.held.append(values)
            self.due = self.held[0][0] + self.delay

    def clear(self) -> None:
        """Forget the held predictions (the clock went back: they belong to another run)."""
        self.held.clear()
        self.due = math.inf

    def release(self, stamp: float) -> None:
        """Before the input stamped ``stamp``: every prediction it is more than ``delay``
        after."""
        held = self.held
        while held and held[0][0] + self.delay < stamp:
            apply_strain_prior(self.estimator, held.popleft(), self.counters)
        self.due = held[0][0] + self.delay if held else math.inf

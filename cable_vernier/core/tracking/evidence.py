"""Whether the tracked length can be believed: whole-mark shift evidence and confirmation.

A length wrong by k whole marks (k dc) predicts every event at the same travel as the right
one, so timing never refutes it; only the colours of the marks do. For every shift k the
evidence is a log-likelihood ratio over the events since the length was identified (or set):

    llr_k += log P(seen | colour at rho + k dc) - log P(seen | colour at rho)
    log P(seen | predicted) = log(1 - m)            seen == predicted
                            = log(m / (colours - 1)) otherwise (m: misread rate, also
                                                    when no mark is predicted there)

max_k llr_k >= shift_alarm drops the length; an identification is published only once
every llr_k <= -shift_confirm, on top of ``confirm_events`` events that fit it, and (the
strain) once the strain model knows the length to ``declare_sigma``:

    var_strained(theta) > declare_sigma^2                  -> wait one more event
    |rho_plain - rho_strained| > 3 sqrt(var_s + var_p)     -> the strain model gives it
                                                              (confirmed by its own events)
"""
from __future__ import annotations

import math

from cable_vernier.core.tracking.kalman import LengthTrack
from cable_vernier.core.tracking.mark_index import MarkIndex


class Evidence:
    """The confirmation of an identified length (``left`` events to go, ``reason``,
    ``settling``: confirmed by events, waiting for the strain; ``settle_strain``: whether
    to wait for it) and the whole-mark shift evidence of the tracked length (``llr``)."""

    def __init__(self, index: MarkIndex, palette_size: int, misread: float,
                 confirm_events: int, shift_alarm: float, shift_confirm: float) -> None:
        self.index = index
        self.dc = index.dc
        self.shifts = [k for k in range(1 - index.marks, index.marks) if k]
        m = min(max(misread, 1e-3), 0.5)
        self.ll_same = math.log(1.0 - m)
        self.ll_other = math.log(m / max(1, palette_size - 1))
        self.confirm_events = confirm_events
        self.shift_alarm = shift_alarm
        self.shift_confirm = shift_confirm
        self.clear()

    def clear(self) -> None:
        """Nothing tracked: no confirmation, no evidence."""
        self.left = 0
        self.reason = ''
        self.settling = False         # confirmed; waiting for the strain to be known
        self.settle_strain = True     # whether to wait for it (not after a tracked prior)
        self.llr = {k: 0.0 for k in self.shifts}

    def start(self, reason: str, settle_strain: bool) -> None:
        """An identified length: published once ``confirm_events`` events fit it."""
        self.left = self.confirm_events
        self.reason = reason
        self.settle_strain = settle_strain

    @property
    def confirming(self) -> bool:
        return self.left > 0

    def renew(self) -> None:
        """The other model gives the length now: a running confirmation starts again."""
        if self.left:
            self.left = self.confirm_events

    def fitted(self) -> bool:
        """One more event fits the identified length; True once the count ran out and every
        whole-mark shift is refuted (then the strain decides, ``strain_verdict``)."""
        self.left -= 1
        if not self.left and self.unrefuted():
            self.left = 1             # a whole-mark shift is not refuted yet
            return False
        return not self.left

    def strain_verdict(self, plain: LengthTrack, strained: LengthTrack, active: LengthTrack,
                       theta: float, travel: float, length_noise: float,
                       declare_sigma: float) -> str:
        """Before publishing an identified length: 'publish', 'wait' (one more event) or
        'strain' (significant: the strain model gives the length; start its confirmation
        with ``start_strained`` after switching)."""
        if not self.settle_strain:
            return 'publish'
        var_strained = strained.variance(theta, travel, length_noise)
        self.settling = True
        if var_strained > declare_sigma ** 2:
            self.left = 1
            return 'wait'
        if active is plain:
            gap = plain.predict(theta) - strained.predict(theta)
            var_plain = plain.variance(theta, travel, length_noise)
            if abs(gap) > 3.0 * math.sqrt(var_strained + var_plain):
                return 'strain'
        return 'publish'

    def start_strained(self) -> None:
        """The strain model took over a finished count: confirmed by its own events first
        (``renew`` restarts only a running count; a 0 count publishes)."""
        self.left = self.confirm_events

    def colours(self, sensor: int, colour: int, rho: float, e: float
                ) -> tuple[int, float] | None:
        """Add an event's colour (``sensor`` seeing ``colour`` at tracked length ``rho``,
        strain ``e``) to the evidence; (shift, nats) when a shift won (drop the length)."""
        index = self.index
        own = self._ll(index.colour_at(sensor, rho, e), colour)
        llr = self.llr
        for shift in llr:
            other = index.colour_at(sensor, rho + shift * self.dc, e)
            llr[shift] += self._ll(other, colour) - own
        shift, worst = max(llr.items(), key=lambda kv: kv[1])
        if self.shift_alarm <= 0 or worst < self.shift_alarm:
            return None
        return shift, worst

    def _ll(self, predicted: int | None, seen: int) -> float:
        return self.ll_same if predicted == seen else self.ll_other

    def unrefuted(self) -> bool:
        """Some whole-mark shift is not yet shift_confirm nats less likely."""
        return any(v > -self.shift_confirm for v in self.llr.values())

    @property
    def margin(self) -> float:
        """Nats by which the colours favour the length over its likeliest shift."""
        return -max(self.llr.values()) if self.llr else math.nan

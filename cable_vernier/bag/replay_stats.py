"""Replay's figures computed as the replay goes, in bounded memory: the error against
``true_cable_length`` (count, RMS, max, p99) and the comparison with a recorded
``cable_length``.

Replay collects a winch's samples in plain lists and hands them here once they number a
block (``replay.BLOCK``, 8192) or the bag ends: each call works on arrays, so the
per-message cost stays a list append. What is kept between calls is bounded:

- ``ErrorHistogram``: count, sum of squares, min and max exactly, and a histogram of
  logarithmic bins for the percentiles: 1024 bins per octave from 2**-30 m (about 1 nm) to
  2**10 m, one bin below (0 to 2**-30 m) and one above. A bin's values lie within 1/1024 of
  its lower edge, so its midpoint is within 2**-11 (0.05 %) of any of them: the p99 (numpy's
  linear interpolation between the two order statistics around rank 0.99 (n - 1), each read
  as its bin's midpoint, clamped to the exact min and max) is within 2**-11 of the exact
  p99, relative, plus 2**-31 m absolute below 2**-30 m. 40,962 int64 counts, 320 KiB.
- ``TruthMatch``: the truth read forward only (a sample stamped before the newest one is
  left out and counted, ``truth_backwards``), kept from the sample that brackets the oldest
  stamp a later length can have (the estimator's newest input; lengths go forward) on, at
  most ``WINDOW`` s of stamps; the lengths not yet bracketed by a
  truth sample wait, for at most ``WINDOW`` s. A length is compared with the truth linearly
  interpolated at its stamp (the same ``np.interp`` on the same two samples as on the whole
  arrays, so the same float), only inside the truth's span. A length whose truth already
  left the window (the lengths' stamps went back, or the truth lagged them by more than
  ``WINDOW`` s in the bag) is not compared and counted (``truth_window_missed``).
- ``RecordedMatch``: replay's (stamp ns, length) against the recorded ones, matched by stamp
  and pair by pair in order (``identical``), each side kept only while the other may still
  reach it (both streams go forward in stamp), at most ``WINDOW`` s.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

WINDOW = 30.0            # s of stamps: what the truth and recorded matches keep at most
SUB_BITS = 10            # 2**10 histogram bins per octave
EXP_MIN = -30            # values below 2**EXP_MIN m share the first bin
EXP_MAX = 10             # values from 2**EXP_MAX m on share the last bin
RESOLUTION = 2.0 ** -(SUB_BITS + 1)   # relative: a bin's midpoint to any value in it
_SUB = 1 << SUB_BITS
_BINS = 2 + (EXP_MAX - EXP_MIN) * _SUB


class ErrorHistogram:
    """Count, RMS, min, max and percentiles of non-negative values, in constant memory."""

    def __init__(self) -> None:
        self.counts = np.zeros(_BINS, dtype=np.int64)
        self.count = 0
        self.sum_sq = 0.0
        self.min = math.inf
        self.max = -math.inf

    def add(self, values: np.ndarray) -> None:
        if not values.size:
            return
        self.count += int(values.size)
        self.sum_sq += float(np.dot(values, values))
        self.min = min(self.min, float(values.min()))
        self.max = max(self.max, float(values.max()))
        index = bin_of(values)
        low = int(index.min())
        found = np.bincount(index - low)      # over the bins in use only: cheap
        self.counts[low:low + found.size] += found

    @property
    def rms(self) -> float | None:
        return math.sqrt(self.sum_sq / self.count) if self.count else None

    def order_statistic(self, rank: int, cumulative: np.ndarray) -> float:
        """The value of the rank-th smallest (0-based), to RESOLUTION."""
        if rank == 0:
            return self.min
        if rank == self.count - 1:
            return self.max
        b = int(np.searchsorted(cumulative, rank, side='right'))
        return min(max(bin_middle(b), self.min), self.max)

    def percentile(self, q: float) -> float | None:
        """numpy's default (linear) percentile, each order statistic read from its bin."""
        if not self.count:
            return None
        cumulative = np.cumsum(self.counts)
        h = (self.count - 1) * q / 100.0
        k = math.floor(h)
        low = self.order_statistic(k, cumulative)
        if k + 1 >= self.count:
            return low
        high = self.order_statistic(k + 1, cumulative)
        return low + (h - k) * (high - low)


def bin_of(values: np.ndarray) -> np.ndarray:
    """Histogram bin of each value (>= 0): 0 below 2**EXP_MIN, then 2**SUB_BITS per octave."""
    mantissa, exponent = np.frexp(values)       # value = mantissa * 2**exponent, [0.5, 1)
    sub = ((mantissa - 0.5) * (2 * _SUB)).astype(np.int64)
    index = 1 + (exponent.astype(np.int64) - 1 - EXP_MIN) * _SUB + sub
    index[values < 2.0 ** EXP_MIN] = 0
    return np.clip(index, 0, _BINS - 1)


def bin_middle(b: int) -> float:
    """The midpoint of bin b (the first and last bins: their finite edge)."""
    if b == 0:
        return 2.0 ** (EXP_MIN - 1)
    if b >= _BINS - 1:
        return 2.0 ** EXP_MAX
    octave, sub = divmod(b - 1, _SUB)
    return math.ldexp(1.0 + (sub + 0.5) / _SUB, octave + EXP_MIN)


def _bracket_start(stamps: np.ndarray, t: float) -> int:
    """Index of the first of the samples needed to interpolate at t and after: the last
    sample at or before t (with any others of the same stamp)."""
    k = int(np.searchsorted(stamps, t, side='right')) - 1
    if k <= 0:
        return 0
    return int(np.searchsorted(stamps, stamps[k], side='left'))


class TruthMatch:
    """|length - truth| of every length, the truth interpolated at the length's stamp."""

    def __init__(self) -> None:
        self.errors = ErrorHistogram()
        self.truth_stamps = np.zeros(0)          # the window: forward only, sorted
        self.truth_values = np.zeros(0)
        self.first_truth: float | None = None    # stamp of the first truth sample kept
        self.newest_truth = -math.inf
        self.newest_length = -math.inf
        self.backwards = 0                       # truth samples left out (stamped back)
        self.missed = 0                          # lengths whose truth left the window
        self.waiting_stamps = np.zeros(0)        # lengths after the newest truth
        self.waiting_lengths = np.zeros(0)

    @property
    def retained(self) -> int:
        """Samples held between blocks (the bound the tests check)."""
        return int(self.truth_stamps.size + self.waiting_stamps.size)

    def update(self, truth_stamps: list[float], truth: list[float], stamps: list[float],
               lengths: list[float], not_before: float | None = None) -> None:
        """A block's truth samples and lengths; ``not_before``: the stamp no later length
        can be older than (the estimator's newest input), when known."""
        if truth_stamps:
            ts = np.asarray(truth_stamps, dtype=np.float64)
            before = np.maximum.accumulate(np.concatenate(([self.newest_truth], ts)))[:-1]
            forward = ts >= before
            self.backwards += int(ts.size - np.count_nonzero(forward))
            if forward.any():
                ts = ts[forward]
                if self.first_truth is None:
                    self.first_truth = float(ts[0])
                self.newest_truth = float(ts[-1])
                self.truth_stamps = np.concatenate((self.truth_stamps, ts))
                self.truth_values = np.concatenate(
                    (self.truth_values, np.asarray(truth, dtype=np.float64)[forward]))
        t = self.waiting_stamps
        v = self.waiting_lengths
        if stamps:
            t = np.concatenate((t, np.asarray(stamps, dtype=np.float64)))
            v = np.concatenate((v, np.asarray(lengths, dtype=np.float64)))
            self.newest_length = max(self.newest_length, float(t.max()))
        ready = t <= self.newest_truth
        self.compare(t[ready], v[ready])
        # Lengths wait for a truth sample at or after their stamp, WINDOW s at most.
        wait = ~ready & (t >= self.newest_length - WINDOW)
        dropped = ~ready & ~wait
        if self.first_truth is not None:   # before the truth's span: never compared
            dropped &= t >= self.first_truth
        self.missed += int(np.count_nonzero(dropped))
        self.waiting_stamps, self.waiting_lengths = t[wait], v[wait]
        # The truth from the bracket of the oldest stamp a length may still have on.
        if self.truth_stamps.size:
            oldest = self.newest_length if not_before is None else not_before
            oldest = min(oldest, self.newest_truth)
            if self.waiting_stamps.size:
                oldest = min(oldest, float(self.waiting_stamps.min()))
            oldest = max(oldest, self.newest_truth - WINDOW)
            start = _bracket_start(self.truth_stamps, oldest)
            if start:
                self.truth_stamps = self.truth_stamps[start:]
                self.truth_values = self.truth_values[start:]

    def compare(self, t: np.ndarray, v: np.ndarray) -> None:
        if not t.size or self.first_truth is None:
            return
        inside = t >= self.first_truth             # before the truth's span: not compared
        lost = inside & (t < self.truth_stamps[0])  # its truth has left the window
        self.missed += int(np.count_nonzero(lost))
        use = inside & ~lost
        if use.any():
            self.errors.add(np.abs(v[use] - np.interp(t[use], self.truth_stamps,
                                                      self.truth_values)))

    def figures(self) -> dict[str, Any]:
        e = self.errors
        return {'compared': e.count, 'rms': e.rms, 'p99': e.percentile(99.0),
                'max': e.max if e.count else None, 'truth_backwards': self.backwards,
                'truth_window_missed': self.missed}


class RecordedMatch:
    """Replay's lengths against the recorded cable_length: stamps in common, the largest
    difference on them, and whether the two sequences are identical."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.samples = 0              # recorded messages with a position
        self.produced = 0             # replay's lengths
        self.matched = 0
        self.max_difference: float | None = None
        self.identical = True
        self.newest_mine = -1 << 63
        self.newest_recorded = -1 << 63
        # pair by pair: the side that is ahead (its unpaired items), 0 mine, 1 recorded
        self.ahead_side = 0
        self.ahead_ns = np.zeros(0, dtype=np.int64)
        self.ahead_values = np.zeros(0)
        # by stamp: what may still match something of the other side
        self.mine_ns = np.zeros(0, dtype=np.int64)
        self.mine_values = np.zeros(0)
        self.rec_ns = np.zeros(0, dtype=np.int64)
        self.rec_values = np.zeros(0)

    @property
    def retained(self) -> int:
        return int(self.ahead_ns.size + self.mine_ns.size + self.rec_ns.size)

    def update(self, mine_ns: list[int], mine: list[float], recorded: list[tuple[int, float]]
               ) -> None:
        window = int(WINDOW * 1e9)
        m_ns = np.asarray(mine_ns, dtype=np.int64)
        m_v = np.asarray(mine, dtype=np.float64)
        r_ns = np.fromiter((ns for ns, _ in recorded), np.int64, len(recorded))
        r_v = np.fromiter((x for _, x in recorded), np.float64, len(recorded))
        self.produced += m_ns.size
        self.samples += r_ns.size
        if m_ns.size:
            self.newest_mine = max(self.newest_mine, int(m_ns.max()))
        if r_ns.size:
            self.newest_recorded = max(self.newest_recorded, int(r_ns.max()))
        self.pair(m_ns, m_v, r_ns, r_v, window)
        # By stamp; the recorded values of one stamp: the last one (as a dict of them).
        r_ns = np.concatenate((self.rec_ns, r_ns))
        r_v = np.concatenate((self.rec_values, r_v))
        order = np.argsort(r_ns, kind='stable')
        r_ns, r_v = r_ns[order], r_v[order]
        last = np.ones(r_ns.size, dtype=bool)
        last[:-1] = r_ns[1:] != r_ns[:-1]
        r_ns, r_v = r_ns[last], r_v[last]
        m_ns = np.concatenate((self.mine_ns, m_ns))
        m_v = np.concatenate((self.mine_values, m_v))
        where = np.minimum(np.searchsorted(r_ns, m_ns), max(r_ns.size - 1, 0))
        found = r_ns[where] == m_ns if r_ns.size else np.zeros(m_ns.size, dtype=bool)
        if found.any():
            self.matched += int(np.count_nonzero(found))
            worst = float(np.abs(m_v[found] - r_v[where[found]]).max())
            self.max_difference = worst if self.max_difference is None else \
                max(self.max_difference, worst)
        # Kept: mine not found and not yet passed by the recorded stamps, recorded not yet
        # passed by mine; neither further than WINDOW behind its own side's newest.
        keep = ~found & (m_ns > self.newest_recorded) & (m_ns >= self.newest_mine - window)
        self.mine_ns, self.mine_values = m_ns[keep], m_v[keep]
        keep = (r_ns >= self.newest_mine) & (r_ns >= self.newest_recorded - window)
        self.rec_ns, self.rec_values = r_ns[keep], r_v[keep]

    def pair(self, m_ns: np.ndarray, m_v: np.ndarray, r_ns: np.ndarray, r_v: np.ndarray,
             window: int) -> None:
        """The k-th length of each side against each other: identical, or not."""
        if not self.identical:
            return
        if self.ahead_side == 0:
            m_ns = np.concatenate((self.ahead_ns, m_ns))
            m_v = np.concatenate((self.ahead_values, m_v))
        else:
            r_ns = np.concatenate((self.ahead_ns, r_ns))
            r_v = np.concatenate((self.ahead_values, r_v))
        n = min(m_ns.size, r_ns.size)
        same = np.array_equal(m_ns[:n], r_ns[:n]) and np.array_equal(m_v[:n], r_v[:n])
        if m_ns.size > n:
            self.ahead_side, self.ahead_ns, self.ahead_values = 0, m_ns[n:], m_v[n:]
        else:
            self.ahead_side, self.ahead_ns, self.ahead_values = 1, r_ns[n:], r_v[n:]
        # The other side that far behind (more than WINDOW of stamps): not the same run.
        if not same or (self.ahead_ns.size
                        and int(self.ahead_ns[-1]) - int(self.ahead_ns[0]) > window):
            self.identical = False
            self.ahead_ns, self.ahead_values = np.zeros(0, dtype=np.int64), np.zeros(0)

    def figures(self) -> dict[str, Any]:
        identical = self.identical and not self.ahead_ns.size and \
            self.produced == self.samples
        return {'topic': self.topic, 'samples': self.samples, 'matched': self.matched,
                'identical': identical, 'max_difference': self.max_difference}

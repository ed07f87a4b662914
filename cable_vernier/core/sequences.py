"""Mark colour sequences: De Bruijn generation, linearisation and window-uniqueness checks."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable


def de_bruijn_cycle(colours: int, window: int) -> list[int]:
    """The lexicographically least cyclic De Bruijn sequence B(k, n) on colours 1..k.

    Every word of ``window`` colours appears exactly once around the cycle of k**n marks
    (Fredricksen-Kessler-Maiorana: concatenate the Lyndon words whose length divides n).
    """
    if colours < 1 or window < 1:
        raise ValueError('colours and window must be at least 1')
    if colours == 1:
        return [1]
    a = [0] * (colours * window)
    out: list[int] = []

    def lyndon(t: int, p: int) -> None:
        if t > window:
            if window % p == 0:
                out.extend(a[1:p + 1])
            return
        a[t] = a[t - p]
        lyndon(t + 1, p)
        for j in range(a[t - p] + 1, colours):
            a[t] = j
            lyndon(t + 1, t)

    lyndon(1, 1)
    return [c + 1 for c in out]


def de_bruijn(colours: int, window: int, marks: int | None = None) -> list[int]:
    """A linear sequence with every window unique: the cycle plus its first n - 1 marks.

    That gives the maximal k**n + n - 1 marks (29 for k = n = 3); ``marks`` truncates it.
    """
    cycle = de_bruijn_cycle(colours, window)
    linear = cycle + cycle[:window - 1] if colours > 1 else [1] * window
    if marks is not None:
        if marks < 1 or marks > len(linear):
            raise ValueError(f'marks must be in 1..{len(linear)} for {colours} colours and '
                             f'window {window} (got {marks})')
        linear = linear[:marks]
    return linear


@dataclass(frozen=True)
class Repeat:
    """A window of colours found at several marks (1-based index of its first mark)."""

    window: tuple[int, ...]
    positions: tuple[int, ...]


def window_repeats(sequence: Iterable[int], window: int) -> list[Repeat]:
    """Every window of ``window`` successive colours that appears more than once."""
    seq = tuple(sequence)
    seen: dict[tuple[int, ...], list[int]] = {}
    for start in range(len(seq) - window + 1):
        seen.setdefault(seq[start:start + window], []).append(start + 1)
    return [Repeat(w, tuple(p)) for w, p in seen.items() if len(p) > 1]


def is_window_unique(sequence: Iterable[int], window: int) -> bool:
    return not window_repeats(sequence, window)


def parse_sequence(raw: object) -> tuple[int, ...]:
    """A sequence from '12312...' (digits 1-9) or a list of positive ints."""
    if isinstance(raw, int) and not isinstance(raw, bool):
        raw = str(raw)
    if isinstance(raw, str):
        text = raw.strip().replace(' ', '').replace(',', '')
        if not text or not text.isdigit() or '0' in text:
            raise ValueError(f'must be digits 1-9 such as 12312 (got {raw!r})')
        return tuple(int(c) for c in text)
    if isinstance(raw, (list, tuple)):
        if not raw:
            raise ValueError('must not be empty')
        if not all(isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in raw):
            raise ValueError(f'must be positive colour ids (got {list(raw)!r})')
        return tuple(raw)
    raise ValueError(f'must be a string of digits or a list of colour ids (got {raw!r})')


def format_sequence(sequence: Iterable[int]) -> str:
    seq = list(sequence)
    if all(1 <= c <= 9 for c in seq):
        return ''.join(str(c) for c in seq)
    return ','.join(str(c) for c in seq)

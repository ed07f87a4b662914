"""Simulated build tolerances of the mast and the cable, and per-sample colour flicker.

A scenario's ``tolerances:`` section (all optional, m):

- ``sensor_offsets``: sensor k sits at k dm + o_k above the mast base (a list, one per
  sensor), or ``sensor_offset_max``: each o_k drawn uniformly in [-max, max];
- ``mark_errors``: mark k1 is printed at (K - k1) dc + b + m_k1 from B (a list, one per
  mark), or ``mark_error_max``: each m_k1 drawn uniformly in [-max, max];
- ``seed``: of those draws (default: the scenario's seed);
- ``flicker``: probability, per colour sample, that a sensor facing a mark reads another
  palette colour (drawn independently for every sample, at rest too).

With them the event of mark k1 on sensor k happens at the length

    rho = (1 + e)(L(k1) + m_k1) - h + k dm + o_k        (eq. 3 with the errors)

i.e. o_k + (1 + e) m_k1 away from its nominal length. Draws use their own random
generators, so a scenario without tolerances gives the same samples as before.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

import numpy as np

from cable_vernier.core.errors import ConfigError

KEYS = {'sensor_offsets', 'sensor_offset_max', 'mark_errors', 'mark_error_max', 'seed',
        'flicker'}


def _number(value: Any, name: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value) or not low <= value <= high:
        raise ConfigError(name, f'must be a number in [{low}, {high}] (got {value!r})')
    return float(value)


def _values(data: Mapping[str, Any], key: str, count: int | None
            ) -> tuple[float, ...] | None:
    value = data.get(key)
    if value is None:
        return None
    if (not isinstance(value, Sequence) or isinstance(value, str)
            or (count is not None and len(value) != count)):
        raise ConfigError(f'tolerances.{key}', f'must be a list of {count} numbers (m)')
    return tuple(_number(v, f'tolerances.{key}[{i}]', -0.5, 0.5) for i, v in enumerate(value))


@dataclass(frozen=True)
class Tolerances:
    """Per-sensor mounting offsets o_k, per-mark print errors m_k1 (m) and the flicker."""

    sensor_offsets: tuple[float, ...] = ()      # index k - 1; empty: none
    mark_errors: tuple[float, ...] = ()         # index k1 - 1; empty: none
    flicker: float = 0.0

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, sensors: int | None,
                     marks: int | None, seed: int) -> 'Tolerances':
        """Validated; ``sensors``/``marks`` None (no winch given): lists of any length,
        and no draws."""
        if not data:
            return cls()
        if not isinstance(data, Mapping):
            raise ConfigError('tolerances', 'must be a mapping')
        for key in data:
            if key not in KEYS:
                raise ConfigError(f'tolerances.{key}',
                                  f'unknown key (expected one of {sorted(KEYS)})')
        draw_seed = data.get('seed', seed)
        if isinstance(draw_seed, bool) or not isinstance(draw_seed, int) or draw_seed < 0:
            raise ConfigError('tolerances.seed', 'must be an integer >= 0')
        rng = np.random.default_rng([draw_seed, 7919])
        out = {}
        for name, count, max_key in (('sensor_offsets', sensors, 'sensor_offset_max'),
                                     ('mark_errors', marks, 'mark_error_max')):
            given = _values(data, name, count)
            if given is not None and max_key in data:
                raise ConfigError(f'tolerances.{max_key}', f'give {name} or {max_key}, '
                                  'not both')
            if given is None and max_key in data:
                if count is None:
                    raise ConfigError(f'tolerances.{max_key}', 'needs the winch '
                                      'configuration (how many sensors and marks)')
                bound = _number(data[max_key], f'tolerances.{max_key}', 0.0, 0.5)
                given = tuple(float(v) for v in rng.uniform(-bound, bound, size=count))
            out[name] = given or ()
        flicker = _number(data.get('flicker', 0.0), 'tolerances.flicker', 0.0, 1.0)
        return cls(out['sensor_offsets'], out['mark_errors'], flicker)

    def sensor_offset(self, k: int) -> float:
        """o_k of sensor k (1-based)."""
        return self.sensor_offsets[k - 1] if self.sensor_offsets else 0.0

    def mark_error(self, mark: int) -> float:
        """m_k1 of mark k1 (1-based); 0 outside the cable."""
        if self.mark_errors and 1 <= mark <= len(self.mark_errors):
            return self.mark_errors[mark - 1]
        return 0.0

    def event_correction(self, mark: int, sensor: int, strain: float = 0.0) -> float:
        """Where the event of (mark, sensor) really is against its nominal length."""
        return self.sensor_offset(sensor) + (1.0 + strain) * self.mark_error(mark)

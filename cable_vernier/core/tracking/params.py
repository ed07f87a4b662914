"""The estimator's tuning: one dataclass, validated on construction, and its parameter table.

Every field carries, as dataclass metadata, its unit, one-line meaning and allowed range
(``low``/``high`` inclusive, or ``choices``), so a driver can declare exactly these
parameters (``parameter_table()``) and every driver (node, replay, benchmark, CAN bridge)
gets the same checks: ``EstimatorParams(...)`` and ``EstimatorParams.from_mapping(...)``
both raise ``ConfigError`` naming the key (``estimator.<field>``).

Numbers are coerced to float (integers stay int for integer fields); ``coiled_at_zero`` and
``path_length`` may be None (unknown: layers learned / the mast height).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
import math
from typing import Any, Mapping

from cable_vernier.core.errors import ConfigError

PREFIX = 'estimator'
BIG = 1e6                             # upper bound of the fields without a natural one


@dataclass(frozen=True)
class ParamInfo:
    """One estimator parameter: what a driver needs to declare and document it."""

    name: str                         # field name (the key after ``estimator.``)
    default: Any
    unit: str                         # '' when dimensionless
    description: str
    low: float | int | None = None    # inclusive range of numbers
    high: float | int | None = None
    choices: tuple[str, ...] = ()     # allowed strings
    optional: bool = False            # None allowed (unknown)


def _p(default: Any, unit: str, description: str, low: float | int | None = 0.0,
       high: float | int | None = BIG, choices: tuple[str, ...] = (),
       optional: bool = False) -> Any:
    """A dataclass field with its table entry as metadata."""
    meta = {'unit': unit, 'description': description, 'low': low, 'high': high,
            'choices': choices, 'optional': optional}
    return field(default=default, metadata=meta)


def _int(default: int, description: str, high: int = 1_000_000) -> Any:
    return _p(default, '', description, 1, high)


@dataclass
class EstimatorParams:
    """Tuning of the estimator; every length in m, angle in rad, time in s."""

    init_method: str = _p('robust', '', 'identification filter', None, None,
                          choices=('window', 'elimination', 'robust'))
    # expected rates, for the identification filter
    misread: float = _p(0.02, '', 'expected probability of a misread colour', 0.0, 1.0)
    miss: float = _p(0.02, '', 'expected probability of a missed mark', 0.0, 1.0)
    spurious: float = _p(0.01, '', 'expected probability of a spurious pulse', 0.0, 1.0)
    odometry_sigma_rel: float = _p(0.05, '', 'relative error of encoder times nominal radius '
                                   'during identification (layers)', 0.0, 1.0)
    coiled_at_zero: float | None = _p(None, 'm', 'cable on the drum at length 0, to predict '
                                      'the layer changes; None: layers learned',
                                      optional=True)
    path_length: float | None = _p(None, 'm', 'cable from the drum to the mast exit A; None: '
                                   'the mast height', optional=True)
    boundary_sigma: float = _p(0.3, 'm', 'uncertainty of coiled_at_zero (the drum model '
                               'adds its radius, pitch and turns to each predicted change)',
                               1e-9)
    # A plain drum's layer adds d within a few %; nesting (0.87 d) is 2.6 sigma off, seen
    # at the first crossings and learned there (state drum.layer_pitch when it is known).
    layer_pitch_sigma_rel: float = _p(0.05, '', 'relative uncertainty of drum.layer_pitch',
                                      1e-6, 1.0)
    # A plain drum holds width / d turns to a fraction of one; more off (nested layers not
    # stated) is seen where the events show the change, and refitted there.
    turns_sigma: float = _p(0.25, '', 'uncertainty of drum.turns_per_layer, turns', 1e-6)
    # Nested layers (a pitch measured off the configured one) hold a count of turns the
    # plain drum's width / d does not tell: the next change is not known better than this.
    turns_sigma_nested: float = _p(1.5, '', 'uncertainty of drum.turns_per_layer once two '
                                   "layers' radii show a pitch more than 2 of its sigmas "
                                   'from drum.layer_pitch, turns', 1e-6)
    colour_latency: float = _p(0.0, 's', 'latency of the colour readings, subtracted from '
                               'their stamps', 0.0, 10.0)
    background: tuple[int, int, int] = _p((25, 25, 25), '', 'RGB of the sensors with no mark '
                                          'in view (three integers 0..255)', 0, 255)
    colour_enter: float = _p(0.35, '', 'colour classifier: distance fraction to enter a '
                             'colour', 0.0, 1.0)
    colour_leave: float = _p(0.5, '', 'colour classifier: distance fraction to leave it',
                             0.0, 1.0)
    event_sigma: float = _p(0.002, 'm', 'standard deviation of a detected mark centre', 1e-6)
    gate_sigmas: float = _p(4.0, '', 'event gate half-width in standard deviations')
    gate_min: float = _p(0.01, 'm', 'narrowest event gate (half-width)')
    gate_max_fraction: float = _p(0.3, '', 'widest event gate, as a fraction of the mark '
                                  'spacing dc')
    length_noise: float = _p(5e-8, 'm^2/m', 'random walk of the length per m travelled')
    radius_noise: float = _p(1e-10, 'm^2/m', 'random walk of the radius per m travelled')
    # Without coiled_at_zero the layer changes are not predicted: the radius must follow
    # them from the events, so it walks faster and starts wider (any of a few layers).
    radius_noise_no_layers: float = _p(1e-7, 'm^2/m', 'random walk of the radius per m '
                                       'travelled without drum geometry')
    strain_min_events: int = _int(1, 'events tracked before the strain model may win')
    radius_sigma_rel: float = _p(0.01, '', 'relative prior uncertainty of an unseen '
                                 "layer's radius")
    strain_sigma: float = _p(0.01, '', 'prior standard deviation of the strain')
    # Largest strain that may take over an identification's confirmation from the
    # strain-free model: a length one Vernier step off (0.4 m) fits the strain model too,
    # with e ~ -0.4 m / L and the radius off (-2.9 % and +17 % were seen at 14 m).
    strain_max: float = _p(0.02, '', 'largest strain that may take over the confirmation '
                           'of an identified length from the strain-free model')
    strain_noise: float = _p(1e-10, '1/s', 'random walk of the strain per s')
    # The strain T/EA at the load the cable is configured for (the statics of the parked
    # platform, say): the strain track starts there until a prediction comes
    # (strain_prior.py); its sigma 0 turns it off.
    strain_nominal: float = _p(0.0, '', 'nominal strain T/EA of the cable, used as the '
                               'predicted strain until one comes', -0.1, 0.1)
    strain_nominal_sigma: float = _p(0.0, '', 'standard deviation of strain_nominal; 0: '
                                     'no nominal strain', 0.0, 0.1)
    lost_after: int = _int(4, 'consecutive rejected events (from 2 sensors or more) that '
                           'make the length lost')
    # Nats by which the colours must favour the tracked length shifted by whole marks
    # (same timing, only colours differ) to drop it: a wrong whole-mark identification
    # is dropped after ~3 events that tell them apart; the right one reaches it with
    # probability <= e^-11.5 = 1e-5 per shift (the rates as modelled). 0 turns it off.
    shift_alarm: float = _p(11.5, 'nat', 'colour evidence for a whole-mark shift of the '
                            'length that drops it; 0: off')
    # An identification is published only once every shift is this many nats less likely
    # than it (one event telling each apart), on top of confirm_events.
    shift_confirm: float = _p(3.0, 'nat', 'colour evidence against every whole-mark shift '
                              'before an identified length is published')
    dead_after: int = _int(3, 'expected events a sensor missed in a row to call it dead')
    health_margin: float = _p(0.05, 'm', 'length past an expected event before calling it '
                              'missed')
    stuck_travel: float = _p(0.15, 'm', 'cable travel with a mark seen continuously that '
                             'calls the sensor stuck')
    # A glint (a reflection, a mark's edge in the noise) lasts milliseconds; a sensor that
    # reads a colour at rest for longer than this is stuck.
    glint_time: float = _p(0.1, 's', 'longest a colour appearing while the drum stands still '
                           'is taken as a glint (discarded); longer, the sensor is stuck')
    max_velocity: float = _p(60.0, 'rad/s', 'fastest drum; a faster encoder step is a jump '
                             '(length lost)')
    jump_tolerance: float = _p(0.5, 'rad', 'encoder step allowed beyond max_velocity * dt')
    encoder_buffer: int = _int(4000, 'encoder samples kept for time alignment')
    colour_buffer: int = _int(4000, 'colour readings waiting for the encoder')
    # A prior at least this good starts tracking (published once confirmed by events), a
    # worse one goes to the identification filter. 0: every prior goes to the filter,
    # because a stale prior one mark (dc) off passed a 2-event confirmation.
    prior_track_sigma: float = _p(0.0, 'm', 'a prior at least this good starts tracking; '
                                  'worse ones go to the identification filter; 0: all do')
    init_refit_events: int = _p(0, '', 'events seen while identifying fitted again once the '
                                'length is known (the radius over that travel); 0: none', 0,
                                1000)
    blend_min: float = _p(0.03, 'm', 'a layer change known worse than this is crossed in '
                          'three radius steps')
    confirm_events: int = _int(2, 'events that must fit an identified length before it is '
                               'published')
    # An identified length is published only once the strain model knows it to this, m: a
    # strained cable shifts every event by e L, which the plain model takes for the length
    # (0.3 % on a 45 m cable: 0.14 m) until the events of a whole sensor cycle show it.
    declare_sigma: float = _p(0.01, 'm', 'standard deviation of the strain model\'s length '
                              'before an identified length is published')
    score_memory: float = _p(0.98, '', 'forgetting of the model log-likelihoods, per event',
                             0.0, 1.0)
    strain_switch: float = _p(6.0, 'nat', 'log-likelihood by which the strain model must win '
                              'to give the length')
    # Mast and cable tolerances learned from the events (tracking.calibration): the prior
    # spread of each sensor's mounting offset and each mark's print error, as built (a 15 m
    # mast and an 80 m cable to a few mm: +-4 mm uniform is 2.3 mm, +-3 mm 1.7 mm). Learned
    # by default; 0 (both) states a mast and cable known exactly (not learned).
    sensor_offset_sigma: float = _p(0.002, 'm', 'mounting tolerance of each sensor (standard '
                                    'deviation of its offset from k dm), learned from the '
                                    'events; 0: known exactly', 0.0, 0.1)
    mark_error_sigma: float = _p(0.0015, 'm', 'print tolerance of each mark (standard '
                                 'deviation of its error from (K - k1) dc + b), learned from '
                                 'the events; 0: known exactly', 0.0, 0.1)
    # Tolerances stated smaller (0 included) are tested against these wider ones: once the
    # events favour them by calibration_alarm nats, /diagnostics warns and they are learned.
    sensor_offset_check: float = _p(0.004, 'm', 'wider mounting tolerance that a smaller '
                                    'sensor_offset_sigma is tested against, and learned with '
                                    'once the events contradict it', 0.0, 0.1)
    mark_error_check: float = _p(0.003, 'm', 'wider print tolerance that a smaller '
                                 'mark_error_sigma is tested against, and learned with once '
                                 'the events contradict it', 0.0, 0.1)
    calibration_alarm: float = _p(11.5, 'nat', 'evidence by which the events must favour '
                                  'sensor_offset_check / mark_error_check over the stated '
                                  'tolerances to warn and learn with them; 0: no check')
    calibration_travel: float = _p(5.0, 'm', 'longest cable travel between two events that '
                                   'calibrate the offsets against each other', 0.01, 1000.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            setattr(self, f.name, check(f.name, getattr(self, f.name)))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, prefix: str = PREFIX
                     ) -> 'EstimatorParams':
        """Validated parameters from a mapping (a scenario's ``estimator:`` section)."""
        if data is None:
            return cls()
        if not isinstance(data, Mapping):
            raise ConfigError(prefix, 'must be a mapping')
        known = cls.__dataclass_fields__
        values: dict[str, Any] = {}
        for key, value in data.items():
            if key not in known:
                raise ConfigError(f'{prefix}.{key}', f'unknown key (expected one of '
                                  f'{sorted(known)})')
            values[key] = check(key, value, prefix)
        return cls(**values)


def _info(f: Any) -> ParamInfo:
    m = f.metadata
    return ParamInfo(f.name, f.default, m['unit'], m['description'], m['low'], m['high'],
                     m['choices'], m['optional'])


TABLE: tuple[ParamInfo, ...] = tuple(_info(f) for f in fields(EstimatorParams))
_BY_NAME = {info.name: info for info in TABLE}


def parameter_table() -> list[ParamInfo]:
    """Every estimator parameter, in field order: name, default, unit, meaning, range."""
    return list(TABLE)


def check(key: str, value: Any, prefix: str = PREFIX) -> Any:
    """``value`` checked against the table entry of ``key`` and coerced to its type, or a
    ConfigError naming ``prefix.key``."""
    info = _BY_NAME[key]
    name = f'{prefix}.{key}'
    if info.choices:
        if value not in info.choices:
            raise ConfigError(name, 'must be ' + ', '.join(repr(c) for c in info.choices[:-1])
                              + f' or {info.choices[-1]!r} (got {value!r})')
        return value
    if isinstance(info.default, tuple):
        if (not isinstance(value, (list, tuple)) or len(value) != 3 or not all(
                isinstance(v, int) and not isinstance(v, bool) and info.low <= v <= info.high
                for v in value)):
            raise ConfigError(name, 'must be three integers 0..255')
        return tuple(value)
    if value is None and info.optional:
        return None
    if isinstance(info.default, int) and not isinstance(info.default, bool):
        if (isinstance(value, bool) or not isinstance(value, int)
                or not info.low <= value <= info.high):
            raise ConfigError(name, f'must be an integer in [{info.low}, {info.high}] '
                              f'(got {value!r})')
        return value
    if (isinstance(value, bool) or not isinstance(value, (int, float))
            or not math.isfinite(value) or value < info.low
            or (info.high is not None and value > info.high)):
        unit = f' {info.unit}' if info.unit else ''
        raise ConfigError(name, f'must be a number in [{info.low:g}, {info.high:g}]{unit} '
                          f'(got {value!r})')
    return float(value)

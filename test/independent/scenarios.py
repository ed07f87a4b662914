"""Scenarios of the independent winch model and the files an integrator would write for them:
the winch configuration (the drum as measured: bare radius + cable diameter) and the
estimator parameters (the drum content given, or not)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from independent.winch_model import Drum, Mast, SensorNoise, simulate, trapezoid_profile

# The paper29 winch's mast and cable (doc/design_toolkit.md): 29 marks every 2 m, 6 sensors
# every 2.4 m in a 15 m mast.
SEQUENCE = '12312112213222323313111333212'
PALETTE = {1: (200, 40, 40), 2: (40, 180, 60), 3: (40, 60, 200)}


@dataclass
class Variant:
    name: str
    pitch_factor: float = 1.0           # true radial step / d
    turns: float = 50.0                 # true turns per layer
    crossover: float = 0.25             # true crossover, turns
    sensor_offset_max: float = 0.0      # m, uniform +- per sensor
    mark_error_sigma: float = 0.0       # m, per mark
    strain: float = 0.0
    sample_misread: float = 0.02
    given: bool = True                  # estimator.coiled_at_zero given
    # sensor offsets / mark errors: None the package's defaults (learned, 2 / 1.5 mm priors),
    # False stated as known exactly (0), True learned with the 4 / 3 mm tolerances stated
    calibrate: bool | None = None
    configured_turns: float | None = None   # what the integrator states (None: not stated)
    # the radius key the integrator writes: bare_radius (with cable_diameter) or
    # first_layer_radius given the bare drum's measure (the misreading: d/2 off)
    radius_key: str = 'bare_radius'
    extra: dict = field(default_factory=dict)


VARIANTS = {
    'plain_given': Variant('plain_given'),
    'plain_learned': Variant('plain_learned', given=False),
    'nested_given': Variant('nested_given', pitch_factor=0.87, turns=48.6, crossover=0.5),
    'nested_learned': Variant('nested_learned', pitch_factor=0.87, turns=48.6, crossover=0.5,
                              given=False),
    'tolerances_given': Variant('tolerances_given', sensor_offset_max=0.004,
                                mark_error_sigma=0.003, calibrate=False),
    'tolerances_default': Variant('tolerances_default', sensor_offset_max=0.004,
                                  mark_error_sigma=0.003),
    'tolerances_calibrated': Variant('tolerances_calibrated', sensor_offset_max=0.004,
                                     mark_error_sigma=0.003, calibrate=True),
    'axis_misread_given': Variant('axis_misread_given', radius_key='first_layer_radius'),
    'flicker_given': Variant('flicker_given', sample_misread=0.10),
    'strain_given': Variant('strain_given', strain=0.003),
}

# The true drum: bare radius 98.0 mm, 4 mm cable; 70 m coiled at L = 0, so the layer
# changes are near L = 38.6 m (layers 0 | 1) and 5.9 m (1 | 2) on the plain drum.
BARE_RADIUS = 0.098
DIAMETER = 0.004
COILED_AT_ZERO = 70.0
# What the integrator measured: the bare drum with a caliper tape (0.3 mm off), the cable
# content to about 10 cm.
MEASURED_BARE_RADIUS = 0.0983
MEASURED_COILED = 70.1
ACCEL = 0.6     # m/s^2, the winch's acceleration


def stops_at_marks(mast: Mast) -> list[float]:
    """Lengths at which a mark faces a sensor (eq. 4), to stop there."""
    k = len(mast.sequence)
    return [(k - k1) * mast.mark_spacing + (s - 1) * mast.sensor_spacing
            for k1, s in ((24, 1), (10, 6), (20, 3))]


def long_script(change: float) -> list[tuple]:
    """Back and forth five times across the layer change near `change` (m), with stops,
    one reversal 0.3 m past the change, then down across the next change and back."""
    c = change
    return [('move', c - 9.0, 0.3),            # identification while coiling
            ('move', c + 7.0, 0.7), ('wait', 2.0),
            ('move', c - 6.0, 0.8),
            ('move', c + 8.0, 0.6), ('wait', 3.0),
            ('move', c - 0.3, 0.4),            # reverse just past the change
            ('move', c + 5.0, 0.4),
            ('move', c - 7.0, 0.9),
            ('move', c + 6.0, 0.5),
            ('move', 3.0, 1.0), ('wait', 2.0),  # across the next change (near 5.9 m)
            ('move', 12.0, 0.6),
            ('move', 3.5, 0.6),
            ('move', c + 4.0, 1.0)]


def short_script(change: float) -> list[tuple]:
    """Identification, then three crossings of the layer change near `change` (the first,
    and one re-crossing each way), a stop over plain cable (a glint there) and a stop with a
    mark under sensor 3 (flicker at rest)."""
    c = change
    return [('move', c - 6.5, 0.4), ('move', c + 4.0, 0.8), ('move', c - 3.5, 0.8),
            ('move', c + 3.5, 0.8), ('move', PLAIN_STOP, 0.5), ('wait', 3.0),
            ('move', MARK_STOP, 0.5), ('wait', 4.0)]


# Stops of the short run: sensor 3 faces mark 9 at 44.8 m (eq. 4: (29 - 9) 2 + 2 x 2.4);
# at 41.1 m every sensor faces plain cable (the nearest mark 0.3 m away).
MARK_STOP = 44.8
PLAIN_STOP = 41.1
GLINT_SENSOR = 2


def plain_stop_glint(start: float, script: list[tuple], rate: float) -> tuple:
    """A 4 ms glint on sensor GLINT_SENSOR in the middle of the stop over plain cable."""
    _, _, waits = trapezoid_profile(start, script, rate, ACCEL)
    return tuple((t0 + 1.5, GLINT_SENSOR) for t0, length in waits
                 if abs(length - PLAIN_STOP) < 1e-9)


def build(variant: Variant, seed: int, short: bool = False, rate: float = 400.0,
          glint: bool = True):
    rng = np.random.default_rng(1000 + seed)
    drum = Drum(bare_radius=BARE_RADIUS, diameter=DIAMETER,
                pitch=variant.pitch_factor * DIAMETER, turns=variant.turns,
                crossover=variant.crossover, coiled_at_zero=COILED_AT_ZERO)
    mast = Mast(sensor_offsets=rng.uniform(-1, 1, 6) * variant.sensor_offset_max,
                mark_errors=rng.normal(0.0, 1.0, len(SEQUENCE)) * variant.mark_error_sigma)
    mast.mark_errors = np.clip(mast.mark_errors, -3 * variant.mark_error_sigma - 1e-12,
                               3 * variant.mark_error_sigma + 1e-12)
    change = drum.layer_changes()[0]['length']
    script = short_script(change) if short else long_script(change)
    if not short:
        for stop in stops_at_marks(mast):
            script.append(('move', stop, 0.5))
            script.append(('wait', 6.0))
    start = change - 3.0
    glints = plain_stop_glint(start, script, rate) if short and glint else ()
    noise = SensorNoise(palette=PALETTE, sample_misread=variant.sample_misread,
                        spurious_rate=0.0 if short else 0.02, glints=glints)
    run = simulate(drum, mast, noise, start, script, rate=rate, accel=ACCEL,
                   strain=variant.strain, seed=seed)
    return drum, mast, run


def winch_config(variant: Variant) -> dict:
    """The winch YAML an integrator writes from measurements: the drum as a bare radius and
    a cable diameter; turns per layer and the radial step not stated (a plain drum assumed)."""
    drum = {variant.radius_key: MEASURED_BARE_RADIUS, 'cable_diameter': DIAMETER,
            'counts_per_rev': 4096, 'width': 0.2}
    if variant.configured_turns is not None:
        drum['turns_per_layer'] = variant.configured_turns
    return {
        'name': f'independent_{variant.name}',
        'mast': {'height': 15.0, 'sensor_spacing': 2.4, 'sensors': 6},
        'cable': {'mark_spacing': 2.0, 'sequence': SEQUENCE, 'window': 3,
                  'dead_length': 12.6, 'mark_width': 0.02},
        'drum': drum,
        'palette': [{'id': i, 'name': n, 'rgb': list(PALETTE[i])}
                    for i, n in ((1, 'red'), (2, 'green'), (3, 'blue'))],
    }


def estimator_params(variant: Variant) -> dict:
    est: dict = {'path_length': 16.0, 'misread': 0.02, 'miss': 0.02, 'spurious': 0.01}
    if variant.given:
        est['coiled_at_zero'] = MEASURED_COILED
    if variant.calibrate is not None:
        est['sensor_offset_sigma'] = 0.004 if variant.calibrate else 0.0
        est['mark_error_sigma'] = 0.003 if variant.calibrate else 0.0
    est.update(variant.extra)
    return {'/**': {'ros__parameters': {'estimator': est}}}


def write_files(variant: Variant, folder: Path) -> tuple[Path, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    config = folder / f'{variant.name}_winch.yaml'
    params = folder / f'{variant.name}_params.yaml'
    config.write_text(yaml.safe_dump(winch_config(variant), sort_keys=False))
    params.write_text(yaml.safe_dump(estimator_params(variant), sort_keys=False))
    return config, params

"""The calibration file: sensor mounting offsets and mark print errors of one winch (YAML).

Written by ``cable-vernier calibrate BAG`` from what the estimator learned over the bag
(``core.tracking.calibration``), loaded by the estimator node (parameter
``calibration_file``) and by replay before the first input, shown by ``cable-vernier
report --calibration FILE``. Keys, all under ``calibration:`` (m, and m^2 for the
covariance):

    winch: /w1                     namespace it was learned in (information)
    config: paper29                winch configuration (information)
    sensors: 6                     must match the winch
    marks: 29                      must match the winch
    pairs: 717                     event pairs it was learned from
    sensor_offsets: [...]          o_k: sensor k sits at k dm + o_k
    sensor_offset_sigmas: [...]
    mark_errors: [...]             m_k1: mark k1 at (K - k1) dc + b + m_k1 from B
    mark_error_sigmas: [...]
    covariance: [[...]]            of [o_1..o_kmax, m_1..m_K] (optional: without it the
                                   sigmas are taken as independent)
"""
from __future__ import annotations

import math
import os
from typing import Any

import yaml

from cable_vernier.core.errors import ConfigError

HEADER = ('# cable-vernier calibration: sensor mounting offsets o_k (sensor k at k dm + o_k) and\n'
          '# mark print errors m_k1 (mark k1 at (K - k1) dc + b + m_k1 from B), m, learned\n'
          '# from the events. Only differences are observable: their common shift keeps\n'
          '# its prior. Load with the estimator parameter calibration_file.\n')


def read_calibration(path: str | os.PathLike) -> dict[str, Any]:
    """The ``calibration:`` mapping of a file; ConfigError names the file and the key."""
    name = str(path)
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ConfigError(name, f'not valid YAML: {exc}'.replace('\n', ' ')) from None
    except OSError as exc:
        raise ConfigError(name, f'cannot read: {exc.strerror}') from None
    if not isinstance(data, dict) or not isinstance(data.get('calibration'), dict):
        raise ConfigError(f'{name}: calibration', 'missing (a mapping of the calibration)')
    cal = data['calibration']
    for key in ('sensors', 'marks'):
        if isinstance(cal.get(key), bool) or not isinstance(cal.get(key), int):
            raise ConfigError(f'{name}: calibration.{key}', 'must be an integer')
    for key in ('sensor_offsets', 'sensor_offset_sigmas', 'mark_errors', 'mark_error_sigmas'):
        values = cal.get(key)
        if not isinstance(values, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in values):
            raise ConfigError(f'{name}: calibration.{key}', 'must be a list of numbers (m)')
    return cal


def write_calibration(path: str | os.PathLike, calibration: dict[str, Any],
                      **info: Any) -> None:
    """Write ``Calibration.to_dict()`` (plus ``info`` such as winch, config) as YAML."""
    data = {'calibration': {**info, **calibration}}
    text = HEADER + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=99)
    try:
        with open(path, 'w', encoding='utf-8') as f:
            f.write(text)
    except OSError as exc:
        raise ConfigError(str(path), f'cannot write: {exc.strerror}') from None


def apply_calibration(estimator: Any, path: str | os.PathLike) -> None:
    """Start ``estimator`` (a LengthEstimator) from the calibration file at ``path``;
    ConfigError when it cannot be read or does not fit the winch."""
    cal = read_calibration(path)
    try:
        estimator.calibration.load(cal)
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f'{path}: calibration', str(exc)) from None

"""EstimatorParams: one validating constructor, and the parameter table drivers declare."""
from __future__ import annotations

from dataclasses import fields

import pytest

from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import EstimatorParams
from cable_vernier.core.tracking.params import parameter_table


@pytest.mark.parametrize('key, value', [
    ('lost_after', 0), ('lost_after', 2.0), ('event_sigma', -1.0), ('misread', 1.5),
    ('gate_min', float('nan')), ('init_method', 'kalman'), ('background', (1, 2)),
    ('background', (0, 0, 256)), ('coiled_at_zero', True), ('shift_alarm', '11')])
def test_direct_construction_and_mapping_both_refuse_naming_the_key(key, value):
    with pytest.raises(ConfigError) as err:
        EstimatorParams(**{key: value})
    assert err.value.key == f'estimator.{key}'
    with pytest.raises(ConfigError) as err:
        EstimatorParams.from_mapping({key: value}, prefix='w1.estimator')
    assert err.value.key == f'w1.estimator.{key}'


def test_values_are_coerced_the_same_by_both_constructors():
    given = {'coiled_at_zero': 62, 'path_length': None, 'background': [1, 2, 3],
             'lost_after': 7, 'misread': 0}
    direct = EstimatorParams(**given)
    assert direct == EstimatorParams.from_mapping(given)
    assert isinstance(direct.coiled_at_zero, float) and direct.background == (1, 2, 3)
    assert isinstance(direct.misread, float) and direct.lost_after == 7
    with pytest.raises(ConfigError) as err:
        EstimatorParams.from_mapping({'gate_sigma': 3})
    assert err.value.key == 'estimator.gate_sigma'


def test_the_table_lists_every_field_with_its_default_unit_and_range():
    table = parameter_table()
    defaults = EstimatorParams()
    assert [i.name for i in table] == [f.name for f in fields(EstimatorParams)]
    for info in table:
        assert info.description and getattr(defaults, info.name) == info.default
        if info.choices:
            assert info.default in info.choices
        elif info.name != 'background' and info.default is not None:
            assert info.low <= info.default <= info.high, info.name
            # both ends of the range are accepted, and just past them refused
            EstimatorParams(**{info.name: info.low})
            EstimatorParams(**{info.name: info.high})
            with pytest.raises(ConfigError):
                EstimatorParams(**{info.name: info.high * 2 + 1})
    units = {i.name: i.unit for i in table}
    assert units['event_sigma'] == 'm' and units['max_velocity'] == 'rad/s'
    assert units['colour_latency'] == 's' and units['misread'] == ''

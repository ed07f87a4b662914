"""The estimator node's state file, without ROS: written when the state changed, read back
into an estimator; anything that is not a state is refused with a reason, never a crash."""
import json

from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import LengthEstimator
from cable_vernier.pipeline.state_file import read_state, StateFileError, StateWriter
import pytest

CONFIG = load_config('paper29')


def test_written_once_per_change_and_read_back(tmp_path):
    path = tmp_path / 'state.json'
    writer = StateWriter(path, 'cable1')
    est = LengthEstimator(CONFIG)
    est.set_length(21.5, 0.001)
    writer.write(est, 21.5, 3.25, stamp=100.0)
    first = path.read_text()
    writer.write(est, 21.5, 3.25, stamp=101.0)        # same state: not rewritten
    assert path.read_text() == first
    state = json.loads(first)
    assert state['cable_name'] == 'cable1' and state['length'] == 21.5
    assert state['angle'] == 3.25 and state['radius'] == pytest.approx(est.radius)
    assert isinstance(state['drum'], dict) and state['calibration'] is None
    fresh = LengthEstimator(CONFIG)
    assert read_state(path, fresh) == (21.5, 3.25, True)
    writer.write(est, None, None, stamp=102.0)        # forgotten: no length to start from
    assert json.loads(path.read_text())['length'] is None
    assert read_state(path, LengthEstimator(CONFIG)) is None
    assert not (tmp_path / 'state.json.tmp').exists()


@pytest.mark.parametrize('text, words', [
    ('[1, 2]', "'list' object has no attribute 'get'"),
    ('{"length": 20.0}', "'radius'"),
    ('{"length": 20.0, "radius": -1.0, "angle": 0.0}', 'must be positive'),
    ('{"length": "x", "radius": 0.1, "angle": 0.0}', "length is 'x'"),
    ('{"length": 20.0, "radius": 0.1, "angle": NaN}', 'angle is nan'),
    ('not json', 'Expecting value')])
def test_what_is_not_a_state_is_refused_with_the_reason(tmp_path, text, words):
    path = tmp_path / 'state.json'
    path.write_text(text)
    with pytest.raises(StateFileError, match=words):
        read_state(path, LengthEstimator(CONFIG))


def test_a_damaged_drum_entry_keeps_the_length(tmp_path):
    path = tmp_path / 'state.json'
    path.write_text(json.dumps({'length': 20.0, 'radius': 0.1, 'angle': 1.0,
                                'drum': {'changes': 'garbage'}}))
    assert read_state(path, LengthEstimator(CONFIG)) == (20.0, 1.0, False)

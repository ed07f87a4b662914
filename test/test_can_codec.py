"""The DBC codec: round trips of every frame, counter wrap-around, and every way a frame is
dropped (unknown ID, wrong length, out-of-range value), on the shipped DBC and on a
replacement one."""
import math
import random

import cantools
from hypothesis import given, settings, strategies as st
import pytest

from cable_vernier.can.codec import (CanCodec, ColourFrame, CommandFrame, CounterUnwrapper,
                                     Dropped, EncoderFrame, HeartbeatFrame, SequenceTracker,
                                     WINCH_ID_SPAN, default_dbc_path)
from cable_vernier.core.errors import ConfigError

CODEC = CanCodec()
winches = st.integers(0, WINCH_ID_SPAN - 1)


def test_shipped_dbc_is_found_and_complete():
    db = cantools.database.load_file(default_dbc_path())
    names = {m.name for m in db.messages}
    assert {'EncoderPosition', 'ColourReading', 'DriveVelocityCommand', 'EncoderHeartbeat',
            'ColourHeartbeat', 'DriveHeartbeat'} <= names
    assert CODEC.counter_modulus == 2 ** 32


@given(winches, st.integers(-2 ** 40, 2 ** 40), st.integers(0, 10 ** 6),
       st.floats(-32.767, 32.767))
def test_encoder_round_trip(winch, counts, sequence, velocity):
    arbitration_id, data = CODEC.encode_encoder(winch, counts, sequence, velocity)
    frame = CODEC.decode(arbitration_id, data)
    assert (frame.winch, frame.counts, frame.sequence) == (winch, counts % 2 ** 32,
                                                           sequence % 256)
    assert abs(frame.velocity - velocity) <= 0.5e-3 + 1e-9


def test_encoder_velocity_saturates_and_is_optional():
    assert CODEC.decode(*CODEC.encode_encoder(0, 0, 0, 99.0)).velocity == 32.767
    assert CODEC.decode(*CODEC.encode_encoder(0, 0, 0, -99.0)).velocity == -32.767
    assert CODEC.decode(*CODEC.encode_encoder(0, 0, 0, float('nan'))).velocity == 0.0


@given(winches, st.integers(1, 16), st.integers(0, 1000),
       st.tuples(*[st.integers(0, 255)] * 3), st.booleans())
def test_rgb_colour_round_trip(winch, sensor, cycle, rgb, fault):
    frame = CODEC.decode(*CODEC.encode_colour(winch, sensor, cycle, rgb, fault=fault))
    assert frame == ColourFrame(winch, sensor, cycle % 256, 'rgb', fault, rgb, 0)


@given(winches, st.integers(1, 16), st.integers(0, 254))
def test_class_colour_round_trip(winch, sensor, class_id):
    frame = CODEC.decode(*CODEC.encode_colour(winch, sensor, 7, class_id=class_id))
    assert frame == ColourFrame(winch, sensor, 7, 'class', False, (0, 0, 0), class_id)


@given(winches, st.sampled_from(['encoder', 'colour', 'drive']),
       st.integers(1, 60000), st.sampled_from([0, 4, 5, 127]), st.integers(0, 255))
def test_heartbeat_round_trip(winch, device, period_ms, state, error):
    frame = CODEC.decode(*CODEC.encode_heartbeat(winch, device, period_ms / 1000, state, error))
    assert frame == HeartbeatFrame(winch, device, state, error, period_ms / 1000)


@given(winches, st.floats(-100, 100))
def test_command_round_trip_within_resolution(winch, velocity):
    frame = CODEC.decode(*CODEC.encode_command(winch, velocity))
    assert isinstance(frame, CommandFrame) and frame.winch == winch
    assert abs(frame.velocity - velocity) <= 0.5e-4 + 1e-12


def test_every_winch_has_its_own_ids():
    ids = set()
    for name in CODEC.messages:
        for winch in range(WINCH_ID_SPAN):
            ids.add(CODEC.arbitration_id(name, winch))
    assert len(ids) == len(CODEC.messages) * WINCH_ID_SPAN
    assert all(i < 0x800 for i in ids)   # standard 11-bit IDs
    with pytest.raises(ConfigError):
        CODEC.arbitration_id('EncoderPosition', WINCH_ID_SPAN)


def test_wrong_lengths_are_dropped_with_the_reason():
    codec = CanCodec()
    frames = [codec.encode_encoder(1, 5, 1), codec.encode_colour(1, 2, 3, (1, 2, 3)),
              codec.encode_heartbeat(1, 'colour', 0.1), codec.encode_command(1, 1.0)]
    dropped = 0
    for arbitration_id, data in frames:
        for length in range(0, 9):
            if length == len(data):
                continue
            payload = (data + bytes(8))[:length]
            result = codec.decode(arbitration_id, payload)
            assert isinstance(result, Dropped) and result.reason == 'wrong_length'
            dropped += 1
    assert codec.counters['wrong_length'] == dropped
    assert codec.decoded == 0


def test_out_of_range_values_are_dropped():
    codec = CanCodec()
    sensor_id, good = codec.encode_colour(0, 1, 0, class_id=3)
    cases = {
        'sensor 0': (sensor_id, bytes([0]) + good[1:]),
        'sensor 17': (sensor_id, bytes([17]) + good[1:]),
        'class 255': (sensor_id, good[:6] + bytes([255])),
        'velocity': (codec.arbitration_id('DriveVelocityCommand', 0),
                     int(100.0001 / 1e-4 + 1).to_bytes(4, 'little', signed=True)),
        'period 0': (codec.arbitration_id('EncoderHeartbeat', 0), bytes([5, 0, 0, 0])),
        'state 200': (codec.arbitration_id('DriveHeartbeat', 0), bytes([200, 0, 100, 0])),
    }
    for what, (arbitration_id, data) in cases.items():
        result = codec.decode(arbitration_id, data)
        assert isinstance(result, Dropped) and result.reason == 'out_of_range', what
    assert codec.counters['out_of_range'] == len(cases)
    assert isinstance(codec.decode(sensor_id, good), ColourFrame)


def test_unknown_ids_remote_and_extended_frames_are_dropped():
    codec = CanCodec()
    known = set(codec.by_id)
    rng = random.Random(3)
    unknown = 0
    for _ in range(2000):
        extended = rng.random() < 0.3
        arbitration_id = rng.randrange(1 << (29 if extended else 11))
        result = codec.decode(arbitration_id, bytes(rng.randrange(256) for _ in range(5)),
                              extended)
        if (extended, arbitration_id) not in known:
            assert isinstance(result, Dropped) and result.reason == 'unknown_id'
            unknown += 1
    assert codec.counters['unknown_id'] == unknown > 1000
    arbitration_id, data = codec.encode_encoder(0, 1, 1)
    assert codec.decode(arbitration_id, data, is_extended=True).reason == 'unknown_id'
    assert codec.decode(arbitration_id, data, is_remote=True).reason == 'remote_frame'


def test_encoding_refuses_out_of_range():
    # cantools' range check (encode's docstring), naming the signal and the value.
    for velocity in (100.5, -100.5):
        with pytest.raises(cantools.database.EncodeError,
                           match=f'"Velocity" value .* but got {velocity}'):
            CODEC.encode_command(0, velocity)
    arbitration_id, data = CODEC.encode_command(0, -100.0)      # the limit itself is in range
    assert CODEC.decode(arbitration_id, data).velocity == pytest.approx(-100.0)
    for bad in ({'sensor': 0}, {'sensor': 17}, {'class_id': 255}, {'rgb': (0, 256, 0)}):
        with pytest.raises(ValueError):
            CODEC.encode_colour(0, **{'sensor': 1, 'cycle': 0, **bad})
    assert CODEC.command_limit() == 100.0


@settings(max_examples=200)
@given(st.sampled_from([2 ** 8, 2 ** 16, 2 ** 32]), st.data())
def test_unwrapping_follows_any_walk_slower_than_half_the_modulus(modulus, data):
    start = data.draw(st.integers(-modulus // 2, modulus // 2 - 1))
    steps = data.draw(st.lists(st.integers(-modulus // 2 + 1, modulus // 2 - 1), max_size=60))
    unwrapper = CounterUnwrapper(modulus)
    assert unwrapper.update(start % modulus) == start
    position = start
    for step in steps:
        position += step
        assert unwrapper.update(position % modulus) == position


def test_unwrapping_counts_wraps_both_ways():
    unwrapper = CounterUnwrapper(2 ** 16)
    values = list(range(65000, 65536, 100)) + list(range(0, 1000, 100))
    for v in values:
        total = unwrapper.update(v)
    assert total == 900   # started at 65000 - 2^16 = -536, wrapped up once
    assert unwrapper.wraps == 1
    for v in reversed(values):
        total = unwrapper.update(v)
    assert total == 65000 - 2 ** 16 and unwrapper.wraps == 2


def test_sequence_gaps_across_the_wrap():
    tracker = SequenceTracker(256)
    for value in [250, 251, 253, 255, 0, 4]:
        tracker.update(value)
    assert tracker.lost == 1 + 1 + 3


REPLACEMENT = '''VERSION ""
NS_ :
BS_:
BU_: Dev Bridge
BO_ 256 EncoderPosition: 3 Dev
 SG_ Counts : 0|16@1+ (1,0) [0|65535] "" Bridge
 SG_ Sequence : 16|4@1+ (1,0) [0|15] "" Bridge
BO_ 288 ColourReading: 8 Dev
 SG_ Sensor : 0|4@1+ (1,0) [1|8] "" Bridge
 SG_ Cycle : 4|4@1+ (1,0) [0|15] "" Bridge
 SG_ Mode : 8|1@1+ (1,0) [0|1] "" Bridge
 SG_ SensorFault : 9|1@1+ (1,0) [0|1] "" Bridge
 SG_ Red : 16|8@1+ (1,0) [0|255] "" Bridge
 SG_ Green : 24|8@1+ (1,0) [0|255] "" Bridge
 SG_ Blue : 32|8@1+ (1,0) [0|255] "" Bridge
 SG_ ClassId : 40|8@1+ (1,0) [0|254] "" Bridge
BO_ 320 DriveVelocityCommand: 2 Bridge
 SG_ Velocity : 7|16@0- (0.001,0) [-30|30] "rad/s" Dev
BO_ 1536 EncoderHeartbeat: 3 Dev
 SG_ State : 0|8@1+ (1,0) [0|127] "" Bridge
 SG_ Error : 8|8@1+ (1,0) [0|255] "" Bridge
 SG_ PeriodMs : 16|8@1+ (10,0) [10|2550] "ms" Bridge
BO_ 1552 ColourHeartbeat: 3 Dev
 SG_ State : 0|8@1+ (1,0) [0|127] "" Bridge
 SG_ Error : 8|8@1+ (1,0) [0|255] "" Bridge
 SG_ PeriodMs : 16|8@1+ (10,0) [10|2550] "ms" Bridge
BO_ 1568 DriveHeartbeat: 3 Dev
 SG_ State : 0|8@1+ (1,0) [0|127] "" Bridge
 SG_ Error : 8|8@1+ (1,0) [0|255] "" Bridge
 SG_ PeriodMs : 16|8@1+ (10,0) [10|2550] "ms" Bridge
'''


def test_replacement_dbc_with_other_ids_layout_and_a_16_bit_counter(tmp_path):
    path = tmp_path / 'integrator.dbc'
    path.write_text(REPLACEMENT)
    codec = CanCodec(str(path))
    assert codec.counter_modulus == 2 ** 16 and codec.cycle_modulus == 16
    arbitration_id, data = codec.encode_encoder(2, 70000, 17)
    assert arbitration_id == 258 and len(data) == 3
    assert codec.decode(arbitration_id, data) == EncoderFrame(2, 70000 % 65536, 1, None)
    arbitration_id, data = codec.encode_command(5, -12.345)
    assert arbitration_id == 325 and len(data) == 2
    assert math.isclose(codec.decode(arbitration_id, data).velocity, -12.345, abs_tol=1e-3)
    assert codec.command_limit() == 30
    # the shipped DBC's encoder ID means nothing here
    assert codec.decode(0x180, bytes(5)).reason == 'unknown_id'


def test_broken_dbc_files_name_the_problem(tmp_path):
    missing = tmp_path / 'missing.dbc'
    missing.write_text(REPLACEMENT.split('BO_ 1568')[0])
    with pytest.raises(ConfigError, match='DriveHeartbeat missing'):
        CanCodec(str(missing))
    overlapping = tmp_path / 'overlap.dbc'
    overlapping.write_text(REPLACEMENT.replace('BO_ 288 ColourReading', 'BO_ 260 ColourReading'))
    with pytest.raises(ConfigError, match='overlap'):
        CanCodec(str(overlapping))
    garbage = tmp_path / 'garbage.dbc'
    garbage.write_text('BO_ this is not a DBC file')
    with pytest.raises(ConfigError, match='cannot parse'):
        CanCodec(str(garbage))
    with pytest.raises(ConfigError, match='no such file'):
        CanCodec(str(tmp_path / 'absent.dbc'))

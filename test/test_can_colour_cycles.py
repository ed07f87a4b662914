"""Property of the bridge's colour-cycle assembly: whatever the order, losses and duplicates
of ColourReading frames, an image is published exactly for the cycles in which every sensor
reported, holding each sensor's first reading of that cycle; nothing else is published."""
from hypothesis import given, settings, strategies as st

from cable_vernier.can.bridge import BridgeCore, ColoursOut, WinchSpec
from cable_vernier.can.codec import CanCodec

CODEC = CanCodec()
SENSORS = 4

frame = st.tuples(st.integers(1, SENSORS), st.integers(0, 255))   # (sensor, red value)
cycle = st.lists(frame, min_size=0, max_size=8)


@settings(max_examples=300, deadline=None)
@given(st.lists(cycle, min_size=1, max_size=12))
def test_only_complete_cycles_are_published_with_first_readings(cycles):
    core = BridgeCore(CanCodec(), [WinchSpec('w', 0, SENSORS, 4096)])
    published, expected = [], []
    for number, frames in enumerate(cycles):
        first = {}
        for sensor, red in frames:
            out = core.handle(*CODEC.encode_colour(0, sensor, number, (red, 1, 2)), 0.0)
            if sensor not in first and len(first) < SENSORS:
                first[sensor] = red
                if len(first) == SENSORS:
                    expected.append([first[s] for s in range(1, SENSORS + 1)])
            if out is not None:
                assert isinstance(out, ColoursOut) and out.readings.shape == (SENSORS, 3)
                published.append([int(v) for v in out.readings[:, 0]])
    assert published == expected
    counters = core.winches[0].counters
    # a partial cycle is known as such when a frame of a later cycle arrives
    incomplete = sum(1 for i, frames in enumerate(cycles)
                     if 0 < len({s for s, _ in frames}) < SENSORS
                     and any(cycles[i + 1:]))
    assert counters['incomplete_cycle'] == incomplete

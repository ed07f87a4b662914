"""Property tests: De Bruijn sequences, event-table invariants, Farey prediction, optimizer,
and configuration validation (every bad key raises a ConfigError naming it)."""
import copy
from fractions import Fraction
import itertools

from hypothesis import given, settings, strategies as st
import pytest

from cable_vernier.config_file import read_yaml
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.events import EventTable
from cable_vernier.core.farey import check_prediction, farey_neighbours, step_bound
from cable_vernier.core.optimize import sweep_dm, vernier_ratios
from cable_vernier.core.sequences import de_bruijn, window_repeats

F = Fraction


def windows(seq, n):
    return [tuple(seq[i:i + n]) for i in range(len(seq) - n + 1)]


# Sequences -------------------------------------------------------------------------------

@pytest.mark.parametrize('colours, window, length', [(3, 3, 29), (3, 4, 84), (4, 3, 66),
                                                     (4, 4, 259)])
def test_de_bruijn_lengths(colours, window, length):
    seq = de_bruijn(colours, window)
    assert len(seq) == length
    assert len(set(windows(seq, window))) == len(seq) - window + 1
    # Maximal: every possible window appears once.
    assert set(windows(seq, window)) == set(itertools.product(range(1, colours + 1),
                                                              repeat=window))


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 5), st.integers(1, 4), st.data())
def test_de_bruijn_truncated_is_valid(colours, window, data):
    full = de_bruijn(colours, window)
    assert len(full) == colours ** window + window - 1
    marks = data.draw(st.integers(window, len(full)))
    seq = de_bruijn(colours, window, marks)
    assert seq == full[:marks]
    assert set(seq) <= set(range(1, colours + 1))
    assert len(set(windows(seq, window))) == marks - window + 1
    assert window_repeats(seq, window) == []


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(1, 3), min_size=3, max_size=30), st.integers(1, 4))
def test_window_repeats_matches_brute_force(seq, window):
    if window > len(seq):
        return
    repeats = {r.window: r.positions for r in window_repeats(seq, window)}
    for w in set(windows(seq, window)):
        starts = tuple(i + 1 for i in range(len(seq) - window + 1)
                       if tuple(seq[i:i + window]) == w)
        if len(starts) > 1:
            assert repeats[w] == starts
        else:
            assert w not in repeats


# Event table -----------------------------------------------------------------------------

centimetres = st.integers(1, 500).map(lambda c: F(c, 100))


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 40), st.integers(1, 12), centimetres, centimetres)
def test_event_table_invariants(marks, sensors, dc, dm):
    table = EventTable(marks, dc, dm, sensors)
    brute = {(marks - k1) * dc + (k - 1) * dm for k1 in range(1, marks + 1)
             for k in range(1, sensors + 1)} - {0}
    assert table.count == len(brute) <= marks * sensors
    assert [table.to_metres(int(t)) for t in table.distinct] == sorted(brute)
    pairs = marks * sensors - 1
    assert table.count + sum(len(c.pairs) - 1 for c in table.coincidences()) == pairs
    steps = [d.value for d in table.deltas()]
    assert sum(d.count for d in table.deltas()) == max(table.count - 1, 0)
    if steps:
        assert max(steps) <= step_bound(dc, dm, sensors)
        if dc <= sensors * dm:
            assert max(steps) <= dm
        check = check_prediction(table)
        assert check.ok, check.unexpected
        assert min(check.predicted) == min(steps)


@settings(max_examples=50, deadline=None)
@given(st.integers(2, 30), st.integers(1, 10), st.integers(1, 400), st.integers(1, 400))
def test_event_table_exact_under_decimal_inputs(marks, sensors, dc_cm, dm_cm):
    # The same geometry from decimal text, from floats and from rationals: one table.
    text = EventTable(marks, F(f'{dc_cm / 100}'), F(f'{dm_cm / 100}'), sensors)
    config = WinchConfig.from_geometry(marks, dc_cm / 100, dm_cm / 100, sensors=sensors)
    from_float = EventTable.from_config(config)
    exact = EventTable(marks, F(dc_cm, 100), F(dm_cm, 100), sensors)
    assert list(text.distinct_metres()) == list(exact.distinct_metres())
    assert list(from_float.distinct_metres()) == list(exact.distinct_metres())
    assert text.deltas() == exact.deltas() == from_float.deltas()


def test_float_coincidence_does_not_split():
    # 2.4*5 == 2*6 exactly: one event length, not two.
    table = EventTable(29, F('2'), F('2.4'), 6)
    assert len(table.pairs_at(F(12))) == 2


@settings(max_examples=100, deadline=None)
@given(st.fractions(min_value=F(1, 50), max_value=5, max_denominator=60), st.integers(1, 12))
def test_farey_neighbours_are_closest(x, order):
    lower, upper = farey_neighbours(x, order)
    assert lower < x < upper
    assert lower.denominator <= order and upper.denominator <= order
    for q in range(1, order + 1):
        for p in range(int(lower * q) - 1, int(upper * q) + 2):
            f = F(p, q)
            assert not lower < f < x and not x < f < upper


# Optimizer against the event table -------------------------------------------------------

@settings(max_examples=25, deadline=None)
@given(st.integers(2, 30), st.integers(50, 300), st.integers(10, 300), st.integers(1, 40),
       st.integers(1, 25), st.one_of(st.none(), st.integers(1, 6)))
def test_sweep_matches_event_table(marks, dc_cm, low_cm, span, step_mm, sensors):
    height = F(15)
    low, step = F(low_cm, 100), F(step_mm, 1000)
    try:
        sweep = sweep_dm(F(dc_cm, 100), marks, height, low, low + span * step, step, sensors)
    except ValueError:
        return   # nothing of that sweep fits in the mast
    for i in range(len(sweep)):
        c = sweep.candidate(i)
        k = sensors if sensors is not None else int(height // c.dm)
        assert c.sensors == k
        table = EventTable(marks, c.dc, c.dm, k)
        assert (c.distinct, c.rho_max) == (table.count, table.rho_max)
        if table.count >= 2:
            first = table.deltas()[0]
            assert (c.min_delta, c.min_count) == (first.value, first.count)
            assert c.mean == pytest.approx(table.mean_delta, rel=1e-12)
        if table.count >= 3:
            assert c.variance == pytest.approx(table.variance_delta, rel=1e-9, abs=1e-15)


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 60), st.integers(50, 500))
def test_vernier_ratios_minimal_step(marks, dc_cm):
    dc = F(dc_cm, 100)
    for r in vernier_ratios(dc, F(15)):
        assert abs(r.dm - dc) == r.min_delta == dc / r.q
        table = EventTable(marks, dc, r.dm, r.sensors)
        assert table.deltas()[0].value == r.min_delta


# Configuration validation ----------------------------------------------------------------

def paper29():
    return copy.deepcopy(read_yaml('paper29'))


def put(data, dotted, value):
    keys = dotted.replace('[', '.').replace(']', '').split('.')
    node = data
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    last = keys[-1]
    if value is DELETE:
        del node[last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return data


DELETE = object()


def test_paper29_is_valid():
    config = WinchConfig.from_mapping(paper29())
    assert (config.cable.marks, config.mast.sensors) == (29, 6)


@pytest.mark.parametrize('key, value', [
    ('mast.height', -1),
    ('mast.height', 'tall'),
    ('mast.sensor_spacing', 16),
    ('mast.sensor_spacing', 0),
    ('mast.sensors', 7),
    ('mast.sensors', 2.5),
    ('mast.colour', 1),
    ('cable.mark_spacing', 0),
    ('cable.mark_spacing', DELETE),
    ('cable.sequence', '12312112213222323313111333213123'),
    ('cable.sequence', '1231204'),
    ('cable.sequence', '123124'),
    ('cable.window', 0),
    ('cable.window', 40),
    ('cable.dead_length', -2),
    ('cable.mark_width', 2.5),
    ('drum.first_layer_radius', 0),
    ('drum.radius', 0.1),          # ambiguous: which radius convention?
    ('drum.layer_pitch', 0.001),   # a layer cannot add a quarter of the cable diameter
    ('drum.turns_per_layer', 80),  # 80 turns of 4 mm do not fit in 0.2 m
    ('drum.counts_per_rev', 1.5),
    ('drum.cable_diameter', 0.5),
    ('drum.spokes', 3),
    ('palette[0].rgb', [300, 0, 0]),
    ('palette[1].id', 0),
    ('palette[1].id', 1),    # a duplicate id: the palette as a whole is wrong
])
def test_bad_key_is_named(key, value):
    data = put(paper29(), key, value)
    with pytest.raises(ConfigError) as info:
        WinchConfig.from_mapping(data)
    expected = 'palette' if (key, value) == ('palette[1].id', 1) else key
    assert info.value.key == expected, str(info.value)
    assert expected in str(info.value)

"""The worked numbers of the paper's sections 5.1-5.2 and its Tables 1-3.

Every expected value below is copied from the paper's text (Merlet, CableCon 2019), except
the errata listed in doc/design.md, which are marked where they apply.
"""
from fractions import Fraction
import math

import pytest

from cable_vernier.core.events import EventTable
from cable_vernier.core.farey import (check_prediction, farey_neighbours, farey_steps,
                                      predict_deltas)
from cable_vernier.core.optimize import default_dm_range, sweep_dm, vernier_ratios

F = Fraction
H = F(15)


def kmax(dm):
    return int(H // F(dm))


def distribution(table):
    return [(d.value, d.count) for d in table.deltas()]


def truncated(value, digits):
    """The paper truncates its printed figures (0.44295 is printed 0.442)."""
    return math.floor(value * 10 ** digits) / 10 ** digits


def as_fractions(pairs):
    return [(F(v), n) for v, n in pairs]


# (dm, rho_max, sensors, [(Δρ, count), ...] as printed: the smallest steps, ascending)
TABLE_1 = [  # dc 3, 20 marks
    ('4.5', '66', 3, [('1.5', 40), ('3', 1)]),
    ('4', '65', 3, [('1', 55), ('2', 2), ('3', 1)]),
    ('3.75', '68.25', 4, [('0.75', 73), ('1.5', 2), ('2.25', 2), ('3', 1)]),
    ('2.5', '69.5', 6, [('0.5', 111), ('1', 2), ('1.5', 2), ('2', 2), ('2.5', 1)]),
    ('2.4', '69', 6, [('0.6', 97), ('1.2', 2), ('1.8', 2), ('2.4', 1)]),
    ('2.15', '67.75', 6, [('0.4', 34), ('0.45', 54), ('0.85', 27)]),
    # Erratum: the paper prints 26 steps of 0.8; eq. (4) gives 27.
    ('1.9', '68.4', 7, [('0.3', 72), ('0.5', 34), ('0.8', 27), ('1.1', 4), ('1.9', 1)]),
    ('1.1', '70.2', 13, [('0.1', 32), ('0.2', 85), ('0.3', 126), ('0.5', 6), ('0.8', 6),
                         ('1.1', 3)]),
]

TABLE_2 = [  # dc 1.5, 40 marks
    # Erratum: the paper swaps the rho_max of these two rows (70.5 and 69.75).
    ('2.4', '70.5', 6, [('0.3', 189), ('0.6', 12), ('0.9', 4), ('1.5', 1)]),
    ('2.25', '69.75', 6, [('0.75', 89), ('1.5', 1)]),
    ('1.6875', '70.3125', 8, [('0.1875', 305)]),
    ('1.8', '71.1', 8, [('0.3', 209), ('0.6', 2), ('0.9', 2), ('1.2', 2), ('1.5', 1)]),
    ('1.83', '71.31', 8, [('0.15', 102), ('0.18', 140), ('0.33', 69)]),
    ('1.66', '71.78', 9, [('0.16', 312), ('0.22', 31)]),
    ('1.35', '72', 11, [('0.15', 392)]),
    ('1.27', '71.2', 11, [('0.11', 136), ('0.12', 175), ('0.23', 118)]),
]


@pytest.mark.parametrize('dc, marks, row', [('3', 20, r) for r in TABLE_1]
                         + [('1.5', 40, r) for r in TABLE_2])
def test_table_rows_event_table(dc, marks, row):
    dm, rho_max, sensors, printed = row
    assert kmax(dm) == sensors
    table = EventTable(marks, F(dc), F(dm), sensors)
    assert table.rho_max == F(rho_max)
    printed = as_fractions(printed)
    assert distribution(table)[:len(printed)] == printed


@pytest.mark.parametrize('dc, marks, rows, low, high, step', [
    ('3', 20, TABLE_1, '1.1', '4.5', '0.05'),
    ('1.5', 40, TABLE_2, '1.2', '2.5', '0.0025'),
])
def test_table_rows_optimizer_sweep(dc, marks, rows, low, high, step):
    sweep = sweep_dm(F(dc), marks, H, F(low), F(high), F(step))
    for dm, rho_max, sensors, printed in rows:
        i = sweep.index_of(F(dm))
        assert i is not None, dm
        c = sweep.candidate(i)
        assert (c.dm, c.sensors, c.rho_max) == (F(dm), sensors, F(rho_max))
        assert (c.min_delta, c.min_count) == (F(printed[0][0]), printed[0][1])


def test_section_5_1_dm_2_4():
    table = EventTable(29, F(2), F('2.4'), kmax('2.4'))
    assert table.sensors == 6
    # 23 pairs (k1 in 7..29, sensor 6) coincide with (k1 - 6, sensor 1).
    assert sum(len(c.pairs) - 1 for c in table.coincidences()) == 23
    assert table.count == 150          # the paper's 174 - 23 = 151 counts rho = 0 too
    assert (table.rho_min, table.rho_max) == (2, 68)
    assert distribution(table) == as_fractions(
        [('0.4', 142), ('0.8', 2), ('1.2', 2), ('1.6', 2), ('2', 1)])
    assert table.mean_delta == pytest.approx(0.44295, abs=5e-6)
    assert truncated(table.mean_delta, 3) == 0.442
    assert table.variance_delta == pytest.approx(0.04571, abs=5e-6)
    # Events (k1, k) and (k1 + 1, k + 1) differ by 0.4.
    assert table.pairs_at(F('10.4')) and table.pairs_at(F('10.8'))


def test_section_5_1_dm_1_3():
    table = EventTable(29, F(2), F('1.3'), kmax('1.3'))
    assert table.sensors == 11
    assert distribution(table) == as_fractions(
        [('0.1', 216), ('0.4', 72), ('0.5', 12), ('0.6', 12), ('0.7', 4), ('1.3', 1)])
    assert (table.rho_min, table.rho_max) == (F('1.3'), 69)
    assert truncated(table.mean_delta, 3) == 0.213
    assert truncated(table.variance_delta, 4) == 0.0322


def test_section_5_2_numbers():
    table = EventTable(29, F(2), F('2.35'), kmax('2.35'))
    assert distribution(table) == as_fractions(
        [('0.25', 23), ('0.35', 140), ('0.6', 2), ('0.95', 2), ('1.3', 2), ('1.65', 2),
         ('2', 1)])
    table = EventTable(29, F(5), F('2.2'), 6)
    assert table.rho_max == 151
    assert distribution(table)[:3] == as_fractions([('0.6', 112), ('1', 27), ('1.6', 30)])
    table = EventTable(29, F(10), F('2.2'), 6)
    assert table.rho_max == 291
    assert distribution(table)[:3] == as_fractions([('1', 28), ('1.2', 56), ('2.2', 88)])


def test_section_5_2_sensor_interval():
    # "For a given kmax, dm should lie in ]h/(kmax + 1), h/kmax]": ]15/7, 2.5] for 6.
    low, high = default_dm_range(H, 6, F('0.01'))
    assert (low, high) == (F('2.15'), F('2.5'))
    sweep = sweep_dm(F(2), 29, H, low, high, F('0.01'), sensors=6)
    assert set(int(s) for s in sweep.sensors) == {6}
    # The dm the paper discusses, read from the same sweep.
    c = sweep.candidate(sweep.index_of(F('2.35')))
    assert (c.min_delta, c.min_count) == (F('0.25'), 23)
    c = sweep.candidate(sweep.index_of(F('2.4')))
    assert (c.min_delta, c.min_count, c.distinct) == (F('0.4'), 142, 150)
    assert c.mean == pytest.approx(0.44295, abs=5e-6)
    assert c.variance == pytest.approx(0.04571, abs=5e-6)


@pytest.mark.parametrize('marks, dc, dm, sensors, delta, count', [
    (12, '5', '3.75', 4, '1.25', 43),
    (15, '4', '3', 5, '1', 58),
    (20, '3', '4', 3, '1', 55),     # erratum: printed as dm 1
    (20, '3', '3.75', 4, '0.75', 73),
    (20, '3', '2.5', 6, '0.5', 111),
    (29, '2', '2.4', 6, '0.4', 142),
    (40, '1.5', '1.35', 11, '0.15', 392),
    (84, '0.7', '1', 15, '0.1', 639),
])
def test_table_3_reproducible_rows(marks, dc, dm, sensors, delta, count):
    table = EventTable(marks, F(dc), F(dm), sensors)
    assert distribution(table)[0] == (F(delta), count)


@pytest.mark.parametrize('dc, rows, listed', [
    ('3', TABLE_1, ['4.5', '4', '3.75', '2.5', '2.4']),
    ('1.5', TABLE_2, ['2.25', '1.6875', '1.8', '1.35']),
])
def test_vernier_ratios_give_the_tables_rows(dc, rows, listed):
    # Section 5.2: dm = dc*p/(p - 1) or dc*p/(p + 1), "being given dc we are able to find all
    # the valid dm"; the tables' rows of that kind are among them, with minimal step dc/q.
    ratios = {r.dm: r for r in vernier_ratios(F(dc), H)}
    printed = {F(dm): (sensors, F(steps[0][0])) for dm, _, sensors, steps in rows}
    for dm in map(F, listed):
        assert dm in ratios
        assert (ratios[dm].sensors, ratios[dm].min_delta) == printed[dm]


# Farey analysis ---------------------------------------------------------------------------

def test_farey_dm_2_4_pairs():
    steps = {p.value: p for p in farey_steps(F(2), F('2.4'), 6, 29)}
    # The paper's pairs (p1/q1, Δρ): (1/1 or 5/4, 0.4), (4/3, 0.8), (3/2, 1.2), (2/1, 1.6).
    ratios = {v: {vec.ratio for vec in p.vectors} for v, p in steps.items()}
    assert ratios[F('0.4')] == {F(1), F(5, 4)}
    assert F(4, 3) in ratios[F('0.8')]
    assert F(3, 2) in ratios[F('1.2')]
    assert F(2) in ratios[F('1.6')]
    # (.., 2): possible as the next mark at the same sensor.
    assert F(2) in steps
    # Beyond the paper's list only dm itself ("Δρ = dm is always possible").
    assert set(steps) - {F('0.4'), F('0.8'), F('1.2'), F('1.6'), F(2)} == {F('2.4')}
    check = check_prediction(EventTable(29, F(2), F('2.4'), 6))
    assert check.ok and check.missing == (F('2.4'),)


def test_farey_dm_1_3_pairs():
    predicted = set(predict_deltas(F(2), F('1.3'), 11, 29))
    # Where the paper's list is right: (2/3, 0.1), (5/8, 0.4), (1/2, 0.6), (1/1, 0.7).
    steps = {p.value: {v.ratio for v in p.vectors} for p in farey_steps(F(2), F('1.3'), 11, 29)}
    assert F(2, 3) in steps[F('0.1')] and F(5, 8) in steps[F('0.4')]
    assert F(1, 2) in steps[F('0.6')] and F(1) in steps[F('0.7')]
    # The paper counts 12 steps of 0.5 and 1 of 1.3 (missing from its Farey list) and none of
    # 0.8, 0.9, 1, 1.1 (in its list): the box condition gets both right.
    assert {F('0.5'), F('1.3')} <= predicted
    assert not {F('0.8'), F('0.9'), F(1), F('1.1')} & predicted
    assert check_prediction(EventTable(29, F(2), F('1.3'), 11)).missing == ()


def test_farey_neighbours_theorem_1():
    # dm/dc = 6/5, order 5: below 1/1 (6*1 - 5*1 = 1), above 5/4 (5*5 - 6*4 = 1).
    assert farey_neighbours(F(6, 5), 5) == (F(1), F(5, 4))
    # dm/dc = 13/20, order 10: the paper's 0.1 and 0.4 come from 2/3 and 5/8.
    assert farey_neighbours(F(13, 20), 10) == (F(5, 8), F(2, 3))


@pytest.mark.parametrize('dc, marks, row', [('3', 20, r) for r in TABLE_1]
                         + [('1.5', 40, r) for r in TABLE_2])
def test_farey_prediction_covers_table_rows(dc, marks, row):
    dm, _, sensors, printed = row
    predicted = set(predict_deltas(F(dc), F(dm), sensors, marks))
    assert {F(v) for v, _ in printed} <= predicted
    assert min(predicted) == F(printed[0][0])

"""Golden data (issue 12, item 1): the outputs of today's code for fixed inputs, recomputed
and compared with test/golden/golden.npz, float for float. A restructuring that keeps the
behaviour passes unchanged; one reordered float operation in the estimator fails, with
where the outputs part. What is stored and when regenerating is legitimate:
test/golden/make_golden.py."""
from __future__ import annotations

import functools

import numpy as np
import pytest

from golden import make_golden as golden

# Exact (atol 0): two runs of the generator on this machine gave identical arrays (no
# threads, no dict-order or wall-time dependence, fixed seeds).
ATOL = 0.0


@functools.lru_cache(maxsize=None)
def stored() -> dict[str, np.ndarray]:
    with np.load(golden.PATH, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


@functools.lru_cache(maxsize=None)
def computed(part: str) -> dict[str, golden.Table]:
    return golden.compute(part)


def where(table: golden.Table, row: int) -> str:
    """The stamp (or key) of a row, for the reader of a failure."""
    for name in ('stamp', 'timestamp', 'key', 'seed'):
        if name in table and row < len(table[name]):
            return f'{name} {table[name][row].item()!r}'
    return 'no stamp'


def column_difference(key: str, column: str, want: np.ndarray, got: np.ndarray, step: int,
                      stamps: golden.Table) -> str | None:
    n = min(len(want), len(got))
    note = '' if len(want) == len(got) else f' (rows: stored {len(want)}, got {len(got)})'
    a, b = want[:n], got[:n]
    if want.dtype.kind == 'f' and got.dtype.kind == 'f':
        same = (np.abs(a - b) <= ATOL) | (np.isnan(a) & np.isnan(b))
    elif want.dtype.kind != got.dtype.kind:
        return f'{key}.{column}: stored {want.dtype}, got {got.dtype}'
    else:
        same = a == b
    if same.all():
        return f'{key}.{column}{note}' if note else None
    bad = np.flatnonzero(~same)
    i = int(bad[0])
    text = (f'{key}.{column}{note}: {bad.size} of {n} compared rows differ; first at row '
            f'{i * step} ({where(stamps, i)}): stored {a[i].item()!r}, got {b[i].item()!r}')
    if a.dtype.kind == 'f' and b.dtype.kind == 'f':
        d = np.abs(a[bad] - b[bad])
        d = d[np.isfinite(d)]
        text += f'; max |diff| {d.max():.3g}' if d.size else '; NaN on one side'
    return text


def differences(part: str, tables: dict[str, golden.Table],
                data: dict[str, np.ndarray]) -> list[str]:
    """Every place where the recomputed tables of ``part`` differ from the stored arrays."""
    out: list[str] = []
    prefix = f'{part}.'
    names = {k[len(prefix):].split('.')[0] for k in data if k.startswith(prefix)}
    for name in sorted(names - set(tables)):
        out.append(f'{prefix}{name}: stored, not computed')
    for name in sorted(set(tables) - names):
        out.append(f'{prefix}{name}: computed, not stored')
    for name in sorted(names & set(tables)):
        key = prefix + name
        got = tables[name]
        step = golden.step_of(key)
        want = {k[len(key) + 1:]: v for k, v in data.items()
                if k.startswith(key + '.') and not k[len(key) + 1:].startswith('@')}
        if set(want) != set(got):
            out.append(f'{key}: columns stored {sorted(want)}, got {sorted(got)}')
        kept = {c: v[::step] for c, v in got.items()}
        for column in sorted(set(want) & set(got)):
            text = column_difference(key, column, want[column], kept[column], step, want)
            if text:
                out.append(text)
        if step > 1:
            rows = len(next(iter(got.values())))
            if rows != int(data[key + '.@rows']):
                out.append(f'{key}: {int(data[key + ".@rows"])} rows stored, {rows} got')
            mine, theirs = golden.digests(got, step), data[key + '.@digest']
            n = min(mine.size, theirs.size)
            bad = np.flatnonzero(mine[:n] != theirs[:n])
            if bad.size:
                j = int(bad[0])
                a, b = j * step, min(rows, (j + 1) * step) - 1
                out.append(f'{key}: {bad.size} of {n} blocks of {step} rows differ from the '
                           f'stored digests; first rows {a}..{b} ({where(got, a)} .. '
                           f'{where(got, b)}; only every {step}th row is stored by value)')
    return out


def check(part: str) -> None:
    problems = differences(part, computed(part), stored())
    assert not problems, (
        f'{part}: the outputs differ from {golden.PATH.name} ({len(problems)} arrays):\n'
        + '\n'.join(problems[:25]))


def test_tracking_benchmark_scenario():
    check('tracking')


def test_estimator_feed_runs_per_input():
    check('feed')


def test_two_winch_bag_through_replay():
    check('bag')


def test_init_cost_evaluation():
    check('init')


def test_golden_is_small():
    assert golden.PATH.stat().st_size < 1_000_000


@pytest.mark.parametrize('row', [32, 33])
def test_a_one_ulp_change_is_reported_with_its_place(row):
    """On a stored row (compared by value) and between two (through the block digest)."""
    tables = computed('feed')
    assert not differences('feed', tables, stored())
    changed = {k: dict(v) for k, v in tables.items()}
    length = changed['seed1_samples']['length'].copy()
    length[row] = np.nextafter(length[row], np.inf)
    changed['seed1_samples']['length'] = length
    problems = differences('feed', changed, stored())
    assert problems and all('feed.seed1_samples' in p for p in problems)
    stamp = repr(tables['seed1_samples']['stamp'][row].item())
    if row % golden.step_of('feed.seed1_samples') == 0:
        assert problems[0].startswith('feed.seed1_samples.length: 1 of ')
        assert f'first at row {row} (stamp {stamp})' in problems[0]
        assert f'got {length[row].item()!r}' in problems[0]
    else:
        assert 'first rows 32..47 (stamp ' in problems[-1]

"""Golden outputs of the code as it was before the restructuring of issue 12, for fixed inputs.

Four parts, each a set of tables (columns of equal length), recomputed by test_golden.py
and compared with the arrays stored in golden.npz:

- ``tracking``: the tracking benchmark scenario (config/scenarios/paper29_60m.yaml, as
  ``cable-vernier benchmark`` and bench/bench_tracking.py run it, its first 245 s): every
  published sample, every event, the counters, the state transitions, the final status and
  the layer model;
- ``feed``: the simulator runs of test/test_estimator_feed.py, through the per-input calls
  (``on_encoder`` / ``on_colours``), the path the live node takes;
- ``bag``: a two-winch bag written from the simulator into a temporary directory, replayed
  with ``replay_bag`` into an output bag: lengths, events, /diagnostics and the report;
- ``init``: the ``init-cost`` evaluation (``evaluate``) of a few trials per filter: distance,
  identified length, wrong flag per trial.

Long sample tables are stored every STEP-th row (to keep the file small), with a 64-bit
digest of every block of STEP rows, so that every row is still checked exactly.

When regenerating (``python test/golden/make_golden.py``) is legitimate: only when an output
is meant to change and the commit says why (a fixed bug, a changed model, a changed
simulator or scenario), or after a numpy / Python upgrade that changes the last bits (check
that the test fails the same way on the old code first). Never to make a restructuring
pass: code moved, split or renamed must reproduce the stored file as it is.
"""
from __future__ import annotations

from dataclasses import replace
import hashlib
import math
import os
from pathlib import Path
import sys
import tempfile
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cable_vernier.bag.replay import replay_bag  # noqa: E402
from cable_vernier.commands.benchmark import estimator_params  # noqa: E402
from cable_vernier.config_file import load_config, load_scenario  # noqa: E402
from cable_vernier.core.estimator import EstimatorParams, LengthEstimator  # noqa: E402
from cable_vernier.core.initialization import (evaluate, make_filter, run_trial,  # noqa: E402
                                               simulate_events, StreamNoise, trial_rng,
                                               wrong_tolerance)
from cable_vernier.core.simulator import SimScenario, WinchSimulator  # noqa: E402

PATH = Path(__file__).with_name('golden.npz')
CONFIG = load_config('paper29')
Table = dict[str, np.ndarray]


def step_of(key: str) -> int:
    """Rows kept of a table: every STEP-th of the long sample tables (the rest through block
    digests), every row of the others."""
    if key == 'tracking.samples':
        return 64
    if key.startswith('feed.') and key.endswith('_samples'):
        return 16
    return 1


# --- tables -------------------------------------------------------------------------------
def columns(rows: list[tuple], names: tuple[str, ...], kinds: str) -> Table:
    """A table from rows; ``kinds`` one letter per column: f float64, i int64, U str."""
    out: Table = {}
    for j, (name, kind) in enumerate(zip(names, kinds)):
        values = [r[j] for r in rows]
        if kind == 'f':
            out[name] = np.array(values, dtype=np.float64)
        elif kind == 'i':
            out[name] = np.array(values, dtype=np.int64)
        else:
            out[name] = np.array([str(v) for v in values], dtype=np.str_)
    return out


def mapping_table(mapping: dict[str, Any]) -> Table:
    """key, value (repr: a float round-trips exactly), in the mapping's order."""
    return columns([(k, repr(v)) for k, v in mapping.items()], ('key', 'value'), 'UU')


def estimator_tables(est: LengthEstimator, samples: list[tuple], events: list[tuple]
                     ) -> dict[str, Table]:
    """What one estimator published and how it ended. ``samples``: (input index, sample);
    ``events``: (input index, event)."""
    return {
        'samples': columns([(i, s.stamp, s.length, s.velocity, s.sigma) for i, s in samples],
                           ('index', 'stamp', 'length', 'velocity', 'sigma'), 'iffff'),
        'events': columns([(i, e.stamp, e.sensor, e.mark, e.colour, e.rho, e.residual,
                            int(e.accepted), e.reason) for i, e in events],
                          ('index', 'stamp', 'sensor', 'mark', 'colour', 'rho', 'residual',
                           'accepted', 'reason'), 'ifiiiffiU'),
        'counters': mapping_table(est.counters),
        'transitions': columns(list(est.transitions), ('stamp', 'from', 'to', 'reason'),
                               'fUUU'),
        'status': mapping_table(est.status()),
    }


def run_per_input(est: LengthEstimator, items: list[tuple[int, float, Any]]
                  ) -> tuple[list[tuple], list[tuple]]:
    """(kind, stamp, value) items, kind 0 encoder and 1 colours, one call each."""
    samples, events = [], []
    for i, (kind, stamp, value) in enumerate(items):
        if kind == 0:
            sample = est.on_encoder(stamp, value)
            if sample is not None:
                samples.append((i, sample))
        else:
            est.on_colours(stamp, value)
        events += [(i, e) for e in est.pop_events()]
    return samples, events


# --- (a) the tracking benchmark -----------------------------------------------------------
# The scenario's first 245 s of 379 (for the test's run time): identification, reversals
# between two events, both ways through the layer change, a stop and reversal at it.
TRACKING_SECONDS = 245.0


def tracking() -> dict[str, Table]:
    scenario = load_scenario('paper29_60m')
    config = load_config(scenario.config)
    sim = WinchSimulator(config, scenario, seed=scenario.seed)
    est = LengthEstimator(config, estimator_params(scenario))
    samples, events = [], []
    # As run_benchmark: each encoder sample, then the colour readings of the same stamp.
    for i, s in enumerate(sim.run(max_time=TRACKING_SECONDS)):
        sample = est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
        if sample is not None:
            samples.append((i, sample))
        events += [(i, e) for e in est.pop_events()]
    out = estimator_tables(est, samples, events)
    layers = est.layer_model()
    out['layer_bounds'] = {'bound': np.array(layers['bounds'], dtype=np.float64),
                           'sigma': np.array(layers['bound_sigma'], dtype=np.float64)}
    out['layer_radii'] = {'radius': np.array(layers['radii'], dtype=np.float64)}
    return out


# --- (b) the runs of test_estimator_feed.py, per input ------------------------------------
RATE = 500.0


def sim_inputs(seed: int, seconds: float, colour_offset: float = 0.0,
               bad: bool = True, speed: float = 12.0
               ) -> tuple[list[tuple[int, float, Any]], SimScenario]:
    """A frozen copy of test_estimator_feed.sim_inputs (that test may change with feed):
    (kind, stamp, value) in processing order; coiling with two reversals, noisy sensors,
    sensor 3 dead for a while, bad inputs and an encoder jump."""
    sc = SimScenario.from_mapping({
        'initial_length': 40.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
        'sensors': {'misread': 0.02, 'miss': 0.02, 'spurious': 0.01, 'jitter': 0.002},
        'failures': [{'sensor': 3, 'mode': 'dead', 'start': 6.0, 'end': 10.0}]}, CONFIG)
    sim = WinchSimulator(CONFIG, sc, seed=seed)
    rng = np.random.default_rng(seed)
    items: list[tuple[int, float, Any]] = []
    steps = int(seconds * RATE)
    for n in range(steps):
        t = n / RATE
        velocity = speed if (0.45 < t / seconds < 0.5 or 0.8 < t / seconds < 0.83) else -speed
        s = sim.step(1.0 / RATE, velocity)
        stamp = 100.0 + s.stamp
        items.append((0, stamp, s.angle))
        items.append((1, stamp + colour_offset, s.rgb.copy()))
        if bad and rng.random() < 0.004:
            choice = rng.integers(5)
            if choice == 0:
                items.append((0, stamp, s.angle + 0.01))
            elif choice == 1:
                items.append((0, stamp + 1e-4, math.nan))
            elif choice == 2:
                items.append((1, stamp - 0.5, s.rgb.copy()))
            elif choice == 3:
                items.append((1, stamp + 2e-4, np.zeros((2, 3), np.uint8)))
            else:
                items.append((1, stamp + 2e-4, np.zeros(CONFIG.mast.sensors, np.uint8)))
    if bad:
        at = int(0.9 * len(items))
        while items[at][0] != 0:
            at += 1
        items.insert(at + 1, (0, items[at][1] + 1e-4, items[at][2] + 50.0))
    items.sort(key=lambda item: (item[1], item[0]))
    return items, sc


def feed() -> dict[str, Table]:
    layers = dict(coiled_at_zero=62.0, path_length=16.0)
    cases: list[tuple[str, list, EstimatorParams, float | None]] = []
    for seed in (1, 2):
        cases.append((f'seed{seed}', sim_inputs(seed, 16.0)[0], EstimatorParams(**layers),
                      None))
    wrong_geometry = sim_inputs(4, 16.0, bad=False)[0]
    for name, error in (('geometry_m3', -3.0), ('geometry_p8', 8.0)):
        cases.append((name, wrong_geometry,
                      EstimatorParams(coiled_at_zero=62.0 + error, path_length=16.0), None))
    cases.append(('no_geometry', sim_inputs(3, 10.0, colour_offset=3e-4, bad=False)[0],
                  EstimatorParams(), None))
    cases.append(('latency_slow', sim_inputs(6, 16.0, bad=False, speed=4.0)[0],
                  EstimatorParams(colour_latency=0.0013, **layers), None))
    start = WinchSimulator(CONFIG, SimScenario.from_mapping({
        'initial_length': 40.0, 'drum': layers}, CONFIG), seed=4).step(1e-6, 0.0).true_length
    cases.append(('set_length', sim_inputs(4, 6.0, bad=False)[0], EstimatorParams(**layers),
                  start))
    items = sim_inputs(5, 8.0, bad=False)[0]
    classifier = LengthEstimator(CONFIG).classifier
    ids = [(k, t, np.array(classifier.classify_rgb(v.tolist()), dtype=np.uint8) if k else v)
           for k, t, v in items]
    cases.append(('class_ids', ids, EstimatorParams(), None))
    out: dict[str, Table] = {}
    for name, items, params, length in cases:
        est = LengthEstimator(CONFIG, params)
        if length is not None:
            est.set_length(length)
        samples, events = run_per_input(est, items)
        for table, value in estimator_tables(est, samples, events).items():
            out[f'{name}_{table}'] = value
    return out


# --- (c) a two-winch bag through replay ---------------------------------------------------
BAG_RATE = 500.0
BAG_SECONDS = 10.0
GAP = (6.0, 6.4)      # s: nothing recorded (a dropout: replay flushes like the node's timer)


def bag_ticks(seed: int, initial: float, speed: float, dead: int) -> list[tuple]:
    """(t, drum angle, rgb, true length) per tick: coiling with one reversal."""
    sc = SimScenario.from_mapping({
        'initial_length': initial,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
        'sensors': {'misread': 0.02, 'miss': 0.02, 'spurious': 0.01, 'jitter': 0.002},
        'failures': [{'sensor': dead, 'mode': 'dead', 'start': 2.0, 'end': 5.0}]}, CONFIG)
    sim = WinchSimulator(CONFIG, sc, seed=seed)
    out = []
    for n in range(int(BAG_SECONDS * BAG_RATE)):
        f = n / (BAG_SECONDS * BAG_RATE)
        s = sim.step(1.0 / BAG_RATE, speed if 0.7 < f < 0.75 else -speed)
        t = 50.0 + s.stamp
        if not GAP[0] <= s.stamp < GAP[1]:
            out.append((t, s.angle, s.rgb.copy(), s.true_length))
    return out


def write_bag(path: Path) -> None:
    """The bag a recorder would write (rosbags directly, not this package's writer)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types

    def header(t: float, frame: str) -> Any:
        ns = int(round(t * 1e9))
        return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
            sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame)

    def joint(t: float, name: str, value: float) -> Any:
        return T['sensor_msgs/msg/JointState'](
            header=header(t, ''), name=[name], position=np.array([value]),
            velocity=np.array([0.0]), effort=np.array([0.0]))

    def image(t: float, rgb: np.ndarray) -> Any:
        return T['sensor_msgs/msg/Image'](
            header=header(t, 'mast'), height=rgb.shape[0], width=1, encoding='rgb8',
            is_bigendian=0, step=3, data=np.ascontiguousarray(rgb, np.uint8).reshape(-1))

    winches = {'/w1': bag_ticks(11, 50.0, 12.0, 3), '/w2': bag_ticks(12, 35.0, 10.0, 5)}
    kinds = (('joint_states', 'sensor_msgs/msg/JointState'),
             ('color_readings', 'sensor_msgs/msg/Image'),
             ('true_cable_length', 'sensor_msgs/msg/JointState'))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {(ns, name): writer.add_connection(f'{ns}/{name}', msgtype, typestore=store)
                 for ns in winches for name, msgtype in kinds}
        for k, (ns, ticks) in enumerate(winches.items()):
            for t, angle, rgb, truth in ticks:
                receive = int(round(t * 1e9)) + 300_000 + 100_000 * k
                msgs = (joint(t, 'drum', angle), image(t, rgb), joint(t, 'cable', truth))
                for i, ((name, msgtype), msg) in enumerate(zip(kinds, msgs)):
                    writer.write(conns[ns, name], receive + 1000 * i,
                                 store.serialize_cdr(msg, msgtype))


def read_outputs(path: Path) -> dict[str, Table]:
    """Every message of the replay's output bag, read with rosbags."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    lengths: dict[str, list] = {}
    events: dict[str, list] = {}
    status, values = [], []
    with Reader(path) as reader:
        for conn, timestamp, data in reader.messages():
            msg = store.deserialize_cdr(data, conn.msgtype)
            ns = conn.topic.rsplit('/', 1)[0]
            if conn.topic.endswith('/cable_length'):
                st = msg.header.stamp
                lengths.setdefault(ns, []).append((
                    timestamp, st.sec * 10**9 + st.nanosec, msg.header.frame_id,
                    ','.join(msg.name), float(msg.position[0]), float(msg.velocity[0])))
            elif conn.topic.endswith('/vernier_events'):
                width = msg.layout.dim[1].size
                for row in np.asarray(msg.data).reshape(-1, width).tolist():
                    events.setdefault(ns, []).append((timestamp, *row))
            else:
                st = msg.header.stamp
                for s in msg.status:
                    status.append((timestamp, st.sec * 10**9 + st.nanosec, int(s.level),
                                   s.name, s.message, s.hardware_id))
                    values += [(timestamp, s.name, kv.key, kv.value) for kv in s.values]
    out: dict[str, Table] = {}
    for ns, rows in lengths.items():
        out[f'{ns[1:]}_lengths'] = columns(
            rows, ('timestamp', 'stamp_ns', 'frame_id', 'name', 'length', 'velocity'),
            'iiUUff')
    for ns, rows in events.items():
        out[f'{ns[1:]}_events'] = columns(
            rows, ('timestamp', 'stamp', 'sensor', 'mark', 'colour', 'rho', 'residual',
                   'accepted'), 'iffffffff')
    out['diagnostics'] = columns(status, ('timestamp', 'stamp_ns', 'level', 'name',
                                          'message', 'hardware_id'), 'iiiUUU')
    out['diagnostic_values'] = columns(values, ('timestamp', 'name', 'key', 'value'), 'iUUU')
    return out


def flat(mapping: dict, prefix: str = '') -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(flat(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def bag(tmp: Path | None = None) -> dict[str, Table]:
    with tempfile.TemporaryDirectory(dir=tmp) as where:
        source = Path(where) / 'two_winches'
        write_bag(source)
        report, runs = replay_bag(source, config=CONFIG, out=Path(where) / 'out')
        out = read_outputs(Path(where) / 'out')
    for w in report['winches']:
        w = dict(w)
        ns = w.pop('namespace')
        out[f'{ns[1:]}_report'] = mapping_table(flat(w))
    for run in runs:
        ns = run.namespace[1:]
        out[f'{ns}_run'] = {'stamp': np.array(run.stamps, dtype=np.float64),
                            'length': np.array(run.lengths, dtype=np.float64)}
        # The estimator as replay left it, exactly (the diagnostics round to 9 digits).
        est = run.estimator
        out[f'{ns}_status'] = mapping_table(est.status())
        out[f'{ns}_transitions'] = columns(list(est.transitions),
                                           ('stamp', 'from', 'to', 'reason'), 'fUUU')
    return out


# --- (d) the init-cost evaluation ---------------------------------------------------------
INIT_CASES = (
    # name, method, filter params, noise, prior (offset, sigma) or None
    ('robust', 'robust', dict(misread=0.05, miss=0.05, spurious=0.01,
                              odometry_sigma_rel=0.01, alpha=1e-6),
     StreamNoise(0.05, 0.05, 0.01, 0.002, 0.005), None),
    ('robust_prior', 'robust', dict(misread=0.02, miss=0.02, spurious=0.01,
                                    odometry_sigma_rel=0.01, alpha=1e-6, prior_length=0.0,
                                    prior_sigma=0.5, prior_outlier=0.01, prior_confirm=1e-4),
     StreamNoise(0.02, 0.02, 0.01, 0.002, 0.0), (0.3, 0.5)),
    ('elimination', 'elimination', {}, StreamNoise(), None),
    ('window', 'window', {}, StreamNoise(), None),
)
INIT_LENGTHS = 20.0 + 1.0 * np.arange(11)
INIT_SEEDS = (3, 4)


def init() -> dict[str, Table]:
    """Per trial, as evaluate() runs them (seed-major, one filter reused), with the length
    the filter declared; evaluate() itself must give the same trial results."""
    out: dict[str, Table] = {}
    tolerance = wrong_tolerance(CONFIG)
    for name, method, params, noise, prior in INIT_CASES:
        offset, sigma = prior if prior else (None, None)
        expected = evaluate(CONFIG, method, INIT_LENGTHS, noise=noise, seeds=INIT_SEEDS,
                            params=params, prior_offset=offset, prior_sigma=sigma)
        filt = make_filter(method, CONFIG, **params)
        rows = []
        for seed in INIT_SEEDS:
            for i, length in enumerate(INIT_LENGTHS.tolist()):
                stream = simulate_events(CONFIG, length, noise=noise, rng=trial_rng(seed, i))
                if prior:
                    filt.params = replace(filt.params, prior_length=length + offset,
                                          prior_sigma=sigma)
                r = run_trial(filt, stream, length, tolerance)
                declared = filt.length() if r.identified else None
                rows.append((seed, r.initial_length, int(r.identified), int(r.wrong),
                             int(r.failed), r.distance, r.events,
                             math.nan if declared is None else declared))
        got = [(r.initial_length, int(r.identified), int(r.wrong), int(r.failed), r.distance,
                r.events) for r in expected]
        if got != [row[1:7] for row in rows]:
            raise AssertionError(f'init {name}: evaluate() differs from its trials run one '
                                 'by one (the golden loop no longer follows evaluate)')
        out[name] = columns(rows, ('seed', 'initial_length', 'identified', 'wrong', 'failed',
                                   'distance', 'events', 'length'), 'ifiiifif')
    return out


PARTS = {'tracking': tracking, 'feed': feed, 'bag': bag, 'init': init}


# --- storage ------------------------------------------------------------------------------
def digests(table: Table, step: int) -> np.ndarray:
    """64-bit digest of each block of ``step`` rows over all columns (numeric only)."""
    cols = [np.ascontiguousarray(table[k]) for k in sorted(table)]
    rows = len(cols[0]) if cols else 0
    out = np.empty((rows + step - 1) // step, dtype=np.uint64)
    for j in range(out.size):
        h = hashlib.blake2b(digest_size=8)
        for c in cols:
            h.update(c[j * step:(j + 1) * step].tobytes())
        out[j] = int.from_bytes(h.digest(), 'little')
    return out


def pack(part: str, tables: dict[str, Table]) -> dict[str, np.ndarray]:
    """Flat arrays for the .npz: ``part.table.column``; long tables every STEP-th row plus
    ``part.table.@rows``, ``@step`` and ``@digest``."""
    out: dict[str, np.ndarray] = {}
    for name, table in tables.items():
        key = f'{part}.{name}'
        step = step_of(key)
        for column, values in table.items():
            out[f'{key}.{column}'] = values[::step]
        if step > 1:
            rows = len(next(iter(table.values())))
            out[f'{key}.@rows'] = np.array(rows, dtype=np.int64)
            out[f'{key}.@step'] = np.array(step, dtype=np.int64)
            out[f'{key}.@digest'] = digests(table, step)
    return out


def compute(part: str, tmp: Path | None = None) -> dict[str, Table]:
    return PARTS[part](tmp) if part == 'bag' else PARTS[part]()


def main() -> int:
    arrays: dict[str, np.ndarray] = {}
    for part in PARTS:
        arrays.update(pack(part, compute(part)))
    np.savez_compressed(PATH, **arrays)
    print(f'{PATH.relative_to(ROOT)}: {len(arrays)} arrays, {os.path.getsize(PATH)} bytes')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Safety of the published cable length: is it ever wrong?

Drives the estimator exactly as the live node does (``ros.pipeline.WinchPipeline`` fed
sensor_msgs-shaped joint_states and color_readings messages, no rclpy) over a grid of
simulated winches: initial lengths across the range, seeds, drum geometry known or not (the
node's default ``estimator.coiled_at_zero`` 0 = unknown), sample rates, noise levels and a
motion like the node's: auto-init style constant drum velocity (``auto_init.velocity``, coil,
or pay out when the cable is too short to coil far), the stop once a length is published,
then a trajectory with reversals (one between two events).

Every published length (on_encoder returned a sample) is compared with the simulator's true
length at its stamp. Wrong: |error| > max(5 sigma, 0.05 m), or |error| > 0.1 m. A
declaration is the first published length after the estimator was not publishing
(identification, or re-identification after a loss); it is wrong when that sample is.

    .venv/bin/python bench/bench_safety.py [--quick | --reduced] [--seeds N] [--jobs N]

prints one JSON object: the grid, the totals and one row per configuration (progress on
stderr). ``grid(quick=True)`` is the smaller grid of test/test_estimator_safety.py.
"""
from __future__ import annotations

import argparse
from dataclasses import replace
import itertools
import json
import sys
import time
from types import SimpleNamespace
from typing import Any

from cable_vernier.config_file import load_config, load_scenario
from cable_vernier.core.estimator import EstimatorParams
from cable_vernier.core.simulator import FailureSpec, Segment, SimScenario, WinchSimulator
from cable_vernier.pipeline.conversions import float_to_stamp
from cable_vernier.pipeline.winch import Output, WinchPipeline

CONFIG = load_config('paper29')
# Simulated winches: the benchmark's (two-layer drum 0.2 % off nominal, 3.5 mm layer pitch,
# 49.5 turns a layer, 2 ms colour latency) and winch_sim's default one (the nominal drum).
DRUMS = {'paper29_60m': load_scenario('paper29_60m'),
         'sim_default': SimScenario.from_mapping({'name': 'sim_default'}, CONFIG)}

# Sensor noise levels (simulator SensorSpec fields) and failures.
NOISE = {
    'clean': {'misread': 0.0, 'miss': 0.0, 'spurious': 0.0},
    'paper29_60m': {},                                     # 2 % misreads/misses, 1 % spurious
    'misreads5': {'misread': 0.05, 'miss': 0.05, 'spurious': 0.03},
    'dead_sensor': {},                                     # paper29_60m + sensor 2 dead
}
DEAD = {'dead_sensor': (FailureSpec(sensor=2, mode='dead', start=0.0),)}

# Node defaults (ros/estimator_node.py): auto_init.velocity 2 rad/s, max_travel 20 m,
# timeout 60 s; estimator.* = EstimatorParams defaults, coiled_at_zero 0 = unknown.
AUTO_VELOCITY = 2.0
AUTO_MAX_TRAVEL = 20.0
AUTO_TIMEOUT = 60.0
LENGTH_MIN, LENGTH_MAX = 2.5, 61.0


def wrong(error: float, sigma: float) -> bool:
    magnitude = abs(error)
    return magnitude > 0.1 or magnitude > max(5.0 * sigma, 0.05)


def estimator_params(geometry: str, coiled_error: float = 0.5) -> EstimatorParams:
    if geometry == 'known':
        # What the benchmark scenario tells the estimator: the drum content to ~0.5 m.
        return EstimatorParams(coiled_at_zero=62.0 + coiled_error, path_length=16.0)
    return EstimatorParams()                 # the node's default: no drum geometry


def scenario(length: float, seed: int, rate: float, noise: str,
             drum: str = 'paper29_60m', strain: float = 0.0,
             drum_overrides: dict[str, float] | None = None) -> SimScenario:
    base = DRUMS[drum]
    noise_base = DRUMS['paper29_60m'].sensors if noise != 'clean' else base.sensors
    sensors = replace(noise_base, **NOISE[noise])
    truth = replace(base.drum, **(drum_overrides or {}))
    return replace(base, name=f'safety_{length:g}_{seed}', seed=seed, rate=rate,
                   initial_length=length, sensors=sensors, failures=DEAD.get(noise, ()),
                   trajectory=(), drum=truth, strain=replace(base.strain, static=strain))


def trajectory(start: float) -> tuple[Segment, ...]:
    """After auto-init: out and back with a reversal between two events, then a long coil
    (across the layer change near 31 m when there) and back."""
    def clip(x: float) -> float:
        return min(LENGTH_MAX, max(LENGTH_MIN, x))
    up = 1.0 if start < 0.5 * (LENGTH_MIN + LENGTH_MAX) else -1.0
    targets = [(start + 3.0 * up, 0.6), (start + 2.75 * up, 0.2), (start + 3.1 * up, 0.2),
               (start - 6.0 * up, 0.8), (start - 5.0 * up, 0.4), (start, 0.6)]
    return tuple(Segment('move', clip(x), v) for x, v in targets)


class Messages:
    """sensor_msgs-shaped messages (the field names conversions.py reads)."""

    @staticmethod
    def header(stamp: float) -> SimpleNamespace:
        sec, nanosec = float_to_stamp(stamp)
        return SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id='')

    @classmethod
    def joint_state(cls, stamp: float, angle: float) -> SimpleNamespace:
        return SimpleNamespace(header=cls.header(stamp), name=['drum'], position=[angle])

    @classmethod
    def image(cls, stamp: float, rgb) -> SimpleNamespace:
        return SimpleNamespace(header=cls.header(stamp), height=rgb.shape[0], width=1,
                               encoding='rgb8', step=3, data=rgb.tobytes())


def run_case(length: float, seed: int, geometry: str, rate: float, noise: str,
             auto_velocity: float = AUTO_VELOCITY, drum: str = 'paper29_60m',
             strain: float = 0.0, drum_overrides: dict[str, float] | None = None,
             coiled_error: float = 0.5, motion: str = 'auto', prior: float | None = None,
             perturb: float = 0.0) -> dict[str, Any]:
    """One simulated winch through the node's input path; the safety figures.

    ``strain``: static cable strain; ``drum_overrides``: DrumTruth fields of the real drum;
    ``coiled_error``: error of the coiled_at_zero told to the estimator (geometry known);
    ``motion`` 'auto' (auto-init, then the trajectory) or 'oscillate' (back and forth over
    1.5 m from power-up, no auto-init); ``prior``: a warm start (the node's state file,
    warm_start_sigma 0.05 m) that is off by this many metres; ``perturb`` (m) is added to
    every published length, to check that the checks fail.
    """
    sc = scenario(length, seed, rate, noise, drum, strain, drum_overrides)
    sim = WinchSimulator(CONFIG, sc, seed=seed)
    pipe = WinchPipeline(CONFIG, 'drum', estimator_params(geometry, coiled_error))
    if prior is not None:
        pipe.estimator.set_prior(length + prior, 0.05, 0.0)
    est = pipe.estimator
    dt = 1.0 / rate
    coil = length - AUTO_MAX_TRAVEL > LENGTH_MIN + 1.0
    command = -auto_velocity if coil else auto_velocity
    truth: dict[int, float] = {}
    stamps: list[int] = []
    published: dict[int, tuple[float, float]] = {}
    auto = True
    auto_result = 'running'
    start_angle = None
    identified_at = None

    def feed(s) -> None:
        key = int(round(s.stamp * 1e9))
        truth[key] = s.true_length
        stamps.append(key)
        out = Output()      # (what the pipeline returns may be its shared empty one)
        out.extend(pipe.on_joint_state(Messages.joint_state(s.stamp, s.angle)))
        out.extend(pipe.on_color_readings(Messages.image(s.stamp, s.rgb)))
        for sample, header in out.lengths:
            k = header.stamp.sec * 10 ** 9 + header.stamp.nanosec
            published[k] = (sample.length + perturb, sample.sigma)

    # Auto-init as the node runs it: constant velocity until a length is published (the
    # node then commands a stop), or its travel/time limits.
    if motion == 'oscillate':
        auto = False
        auto_result = 'none'
        sign = -1.0 if coil else 1.0
        sim.scenario = replace(sim.scenario, trajectory=tuple(
            Segment('move', length + sign * x, 0.3) for x in (1.5, 0.2, 1.2, 0.4, 1.5, 0.0)))
        for s in sim.run(max_time=300.0):
            feed(s)
    while auto:
        s = sim.step(dt, command)
        feed(s)
        if start_angle is None:
            start_angle = s.angle
        travel = abs(s.angle - start_angle) * CONFIG.drum.radius
        if published:
            auto_result = 'identified'
            identified_at = {'time': s.stamp, 'travel': travel}
            auto = False
        elif travel > AUTO_MAX_TRAVEL:
            auto_result = 'travel limit'
            auto = False
        elif s.stamp > AUTO_TIMEOUT:
            auto_result = 'time limit'
            auto = False
    for _ in range(int(rate)):            # the drum stops (acceleration-limited)
        feed(sim.step(dt, 0.0))
    sim.scenario = replace(sim.scenario, trajectory=trajectory(sim.rho))
    for s in sim.run(max_time=sim.t + 300.0):
        feed(s)
    out = pipe.flush()
    for sample, header in out.lengths:
        k = header.stamp.sec * 10 ** 9 + header.stamp.nanosec
        published[k] = (sample.length + perturb, sample.sigma)

    worst = 0.0
    worst_ratio = 0.0
    wrong_samples = 0
    declarations = 0
    wrong_declarations = []
    first_declaration = None
    previous = False
    for key in stamps:
        value = published.get(key)
        if value is None:
            previous = False
            continue
        estimate, sigma = value
        error = estimate - truth[key]
        bad = wrong(error, sigma)
        wrong_samples += bad
        if abs(error) > abs(worst):
            worst = error
        if sigma > 0:
            worst_ratio = max(worst_ratio, abs(error) / sigma)
        if not previous:
            declarations += 1
            row = {'time': key * 1e-9, 'error': error, 'sigma': sigma}
            if first_declaration is None:
                first_declaration = row
            if bad:
                wrong_declarations.append(row)
        previous = True
    c = est.counters
    return {
        'length': length, 'seed': seed, 'geometry': geometry, 'rate': rate, 'noise': noise,
        'auto_velocity': auto_velocity, 'drum': drum, 'auto_init': auto_result,
        'identified_at': identified_at, 'strain': strain, 'drum_overrides': drum_overrides,
        'coiled_error': coiled_error, 'motion': motion, 'prior': prior,
        'samples': len(stamps), 'published': len(published),
        'declarations': declarations, 'wrong_declarations': len(wrong_declarations),
        'wrong_declaration_rows': wrong_declarations[:5], 'first_declaration': first_declaration,
        'wrong_samples': wrong_samples, 'worst_error': worst, 'worst_error_sigmas': worst_ratio,
        'lost': c['lost'], 'init_restarts': c['init_restarts'],
        'final_state': est.state.value, 'layer_geometry': est.status()['layer_geometry'],
    }


def grid(quick: bool = False, seeds: int = 2) -> list[dict[str, Any]]:
    """The configurations: the full grid, or the test's smaller one."""
    if quick:
        cases = []
        for length, seed in ((22.0, 3), (40.0, 5), (12.0, 7), (55.0, 11)):
            for geometry in ('unknown', 'known'):
                cases.append({'length': length, 'seed': seed, 'geometry': geometry,
                              'rate': 200.0, 'noise': 'paper29_60m'})
        cases.append({'length': 31.0, 'seed': 2, 'geometry': 'unknown', 'rate': 100.0,
                      'noise': 'misreads5', 'auto_velocity': 8.0})
        cases.append({'length': 46.0, 'seed': 4, 'geometry': 'unknown', 'rate': 100.0,
                      'noise': 'dead_sensor'})
        cases.append({'length': 22.0, 'seed': 3, 'geometry': 'unknown', 'rate': 200.0,
                      'noise': 'clean', 'auto_velocity': 8.0, 'drum': 'sim_default'})
        return cases
    cases = []
    for length, seed, geometry, rate, noise in itertools.product(
            (5.0, 12.0, 22.0, 31.0, 40.0, 50.0, 60.0), range(1, seeds + 1),
            ('unknown', 'known'), (100.0, 200.0, 1000.0), tuple(NOISE)):
        if rate == 1000.0 and seed > 1:
            continue                       # 1 kHz is 5-10 times the cost: one seed
        cases.append({'length': length, 'seed': seed, 'geometry': geometry, 'rate': rate,
                      'noise': noise})
    # The node's faster auto-init (the ROS tests' 8 rad/s) at 200 Hz.
    for length, seed, geometry in itertools.product((12.0, 22.0, 31.0, 50.0),
                                                    range(1, seeds + 1),
                                                    ('unknown', 'known')):
        cases.append({'length': length, 'seed': seed, 'geometry': geometry, 'rate': 200.0,
                      'noise': 'paper29_60m', 'auto_velocity': 8.0})
    # winch_sim's default winch (the earlier wrong-length report: 22 m, seed 3, 200 Hz).
    for length, seed, geometry, noise, velocity in itertools.product(
            (5.0, 12.0, 22.0, 31.0, 40.0, 50.0, 60.0), (3,) + tuple(range(1, seeds + 1)),
            ('unknown', 'known'), ('clean', 'paper29_60m'), (2.0, 8.0)):
        cases.append({'length': length, 'seed': seed, 'geometry': geometry, 'rate': 200.0,
                      'noise': noise, 'auto_velocity': velocity, 'drum': 'sim_default'})
    # Beyond the node's defaults: cable strain, a stale warm-start prior (the state file),
    # deeper drums (more layers than the radius guess), a wrong coiled_at_zero, and back and
    # forth motion from power-up instead of auto-init.
    for length in (12.0, 22.0, 35.0, 45.0, 58.0):
        for strain, geometry in itertools.product((0.003, 0.01, -0.005), ('unknown', 'known')):
            cases.append({'length': length, 'seed': 1, 'geometry': geometry, 'rate': 200.0,
                          'noise': 'paper29_60m', 'strain': strain})
        for prior in (0.03, 0.3, 2.0, 4.0):
            cases.append({'length': length, 'seed': 1, 'geometry': 'unknown', 'rate': 200.0,
                          'noise': 'paper29_60m', 'prior': prior})
        for coiled in (95.0, 130.0):
            cases.append({'length': length, 'seed': 1, 'geometry': 'unknown', 'rate': 200.0,
                          'noise': 'paper29_60m', 'drum_overrides': {'coiled_at_zero': coiled}})
        for error in (3.0, -3.0, 10.0):
            cases.append({'length': length, 'seed': 1, 'geometry': 'known', 'rate': 200.0,
                          'noise': 'paper29_60m', 'coiled_error': error})
        for geometry, noise in itertools.product(('unknown', 'known'),
                                                 ('paper29_60m', 'misreads5')):
            cases.append({'length': length, 'seed': 2, 'geometry': geometry, 'rate': 200.0,
                          'noise': noise, 'motion': 'oscillate'})
        # Colour readings too sparse for the drum's speed (a low rate, a stalled process):
        # at 5 Hz a mark may pass unseen, at 20 Hz its edges are 10-25 mm apart in readings.
        for rate, geometry in itertools.product((5.0, 20.0), ('unknown', 'known')):
            cases.append({'length': length, 'seed': 1, 'geometry': geometry, 'rate': rate,
                          'noise': 'paper29_60m'})
    return cases


def reduced(cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A shorter sweep for a busy machine: no 1 kHz, every case beyond the node's defaults
    (strain, stale prior, deeper drum, wrong coiled_at_zero, oscillation, sparse readings),
    a third of the others."""
    cases = [c for c in cases if c['rate'] != 1000.0]
    beyond = ('strain', 'prior', 'drum_overrides', 'coiled_error', 'motion')
    special = [c for c in cases if any(k in c for k in beyond) or c['rate'] < 100.0]
    plain = [c for c in cases if not any(k in c for k in beyond) and c['rate'] >= 100.0]
    return special + plain[::3]


def _run(case: dict[str, Any]) -> dict[str, Any]:
    return run_case(**case)


KEYS = ('length', 'seed', 'geometry', 'rate', 'noise', 'auto_velocity', 'drum', 'strain',
        'prior', 'drum_overrides', 'coiled_error', 'motion')


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    worst = max(rows, key=lambda r: abs(r['worst_error']))
    return {
        'configurations': len(rows),
        'published_samples': sum(r['published'] for r in rows),
        'wrong_samples': sum(r['wrong_samples'] for r in rows),
        'declarations': sum(r['declarations'] for r in rows),
        'wrong_declarations': sum(r['wrong_declarations'] for r in rows),
        'never_identified': sum(1 for r in rows if r['declarations'] == 0),
        'auto_init_failed': sum(1 for r in rows if r['auto_init'] not in ('identified',
                                                                          'none')),
        'lost': sum(r['lost'] for r in rows),
        'worst_error': worst['worst_error'],
        'worst_case': {k: worst[k] for k in KEYS},
        'configurations_with_wrong_samples': [
            {k: r[k] for k in KEYS + ('wrong_samples', 'wrong_declarations', 'worst_error')}
            for r in rows if r['wrong_samples']],
    }


def progress(i: int, n: int, row: dict[str, Any]) -> None:
    print(f'[{i + 1}/{n}] ' + ' '.join(str(row[k]) for k in KEYS) + f': {row["auto_init"]}, '
          f'{row["declarations"]} declarations ({row["wrong_declarations"]} wrong), wrong '
          f'samples {row["wrong_samples"]}, worst {row["worst_error"]:+.4f} m',
          file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true', help="the test's smaller grid")
    parser.add_argument('--seeds', type=int, default=2, help='seeds per configuration')
    parser.add_argument('--jobs', type=int, default=1, help='worker processes')
    parser.add_argument('--reduced', action='store_true', help='no 1 kHz, every case beyond '
                        "the node's defaults and a third of the others")
    args = parser.parse_args(argv)
    cases = grid(args.quick, args.seeds)
    if args.reduced:
        cases = reduced(cases)
    start = time.perf_counter()
    rows = []
    if args.jobs > 1:
        from multiprocessing import Pool
        with Pool(args.jobs) as pool:
            for i, row in enumerate(pool.imap(_run, cases)):
                rows.append(row)
                progress(i, len(cases), row)
    else:
        for i, case in enumerate(cases):
            row = _run(case)
            rows.append(row)
            progress(i, len(cases), row)
    result = {
        'definition': 'wrong: |error| > max(5 sigma, 0.05 m) or |error| > 0.1 m; a '
                      'declaration is the first published length after not publishing',
        'input_path': 'ros.pipeline.WinchPipeline (joint_states + rgb8 color_readings)',
        'summary': summarize(rows),
        'wall_time': time.perf_counter() - start,
        'rows': rows,
    }
    print(json.dumps(result, indent=1, default=lambda x: None if x != x else x))
    return 0


if __name__ == '__main__':
    sys.exit(main())

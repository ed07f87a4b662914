"""``cable-vernier benchmark``: accuracy of the length tracking against simulator truth.

On the same simulated run (a scenario of config/scenarios/), side by side: the Vernier
estimator (identification, then tracking); encoder only with the nominal drum radius and a
perfect initial length; encoder only with the best constant radius fitted in hindsight.
Errors in metres, counted from the end of the estimator's initialization.
"""
from __future__ import annotations

import argparse
import math
import time
from typing import Any

import numpy as np

from cable_vernier.commands.common import print_json
from cable_vernier.config_file import load_config, load_scenario
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import EstimatorParams, LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator

NAME = 'benchmark'
HELP = 'tracking accuracy on a simulated scenario: Vernier vs encoder-only baselines'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--scenario', required=True, metavar='FILE',
                        help='scenario YAML (a path, or a name in config/scenarios/ such as '
                        'paper29_60m)')
    parser.add_argument('--json', action='store_true', help='machine-readable output')
    parser.add_argument('--plot', metavar='FILE', help='write error against time (PNG)')


def stats(error: np.ndarray) -> dict[str, float]:
    error = error[np.isfinite(error)]
    if error.size == 0:
        return {'rms': math.nan, 'p99': math.nan, 'max': math.nan}
    magnitude = np.abs(error)
    return {'rms': float(np.sqrt(np.mean(error ** 2))),
            'p99': float(np.percentile(magnitude, 99)), 'max': float(magnitude.max())}


def estimator_params(scenario: SimScenario) -> EstimatorParams:
    """The scenario's ``estimator:`` section; the drum's cable data default to the truth."""
    values = dict(scenario.estimator)
    values.setdefault('coiled_at_zero', scenario.drum.coiled_at_zero)
    values.setdefault('path_length', scenario.drum.path_length)
    values.setdefault('colour_latency', scenario.sensors.latency)
    values.setdefault('background', list(scenario.sensors.background))
    return EstimatorParams.from_mapping(values)


def crossings(t: np.ndarray, layer: np.ndarray, true: np.ndarray, error: np.ndarray,
              radius: np.ndarray, event_stamps: np.ndarray) -> list[dict[str, Any]]:
    """Every crossing of a layer change by the true cable, in order, with the largest length
    error from it to the next crossing (or the end): ``change`` i lies between layers i and
    i + 1; ``first``: the first crossing of that change in the run. ``bound``: what a
    never-seen change of that radius step costs, |dr| / r x the cable travel from the
    crossing to the next used event (the travel on the wrong radius before an event can
    tell); NaN when no event followed."""
    moved = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(true)))))
    where = np.flatnonzero(np.diff(layer) != 0) + 1
    out: list[dict[str, Any]] = []
    seen: set[int] = set()
    for n, i in enumerate(where):
        end = int(where[n + 1]) if n + 1 < len(where) else len(t)
        change = int(min(layer[i], layer[i - 1]))
        window = np.abs(error[i:end])
        worst = int(np.nanargmax(window)) if np.any(np.isfinite(window)) else 0
        window = window[np.isfinite(window)]
        after = np.searchsorted(event_stamps, t[i])
        bound = math.nan
        if after < len(event_stamps):
            j = min(int(np.searchsorted(t, event_stamps[after])), len(t) - 1)
            step = abs(radius[i] - radius[i - 1]) / radius[i]
            bound = float(step * (moved[j] - moved[i]))
        out.append({'t': float(t[i]), 'change': change, 'length': float(true[i]),
                    'direction': 'coiling' if layer[i] > layer[i - 1] else 'paying out',
                    'first': change not in seen,
                    'max': float(np.max(np.abs(window))) if window.size else math.nan,
                    'bound': bound, 'max_after': float(moved[i + worst] - moved[i])})
        seen.add(change)
    return out


def crossing_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Largest error over the first crossings and over the re-crossings (m), and the worst
    first crossing against its bound."""
    first = [r['max'] for r in rows if r['first'] and math.isfinite(r['max'])]
    again = [r['max'] for r in rows if not r['first'] and math.isfinite(r['max'])]
    ratio = [r['max'] / r['bound'] for r in rows
             if r['first'] and math.isfinite(r['max']) and r['bound'] > 0]
    return {'first_crossings': len(first), 're_crossings': len(again),
            'first_max': max(first, default=math.nan),
            'recross_max': max(again, default=math.nan),
            'first_over_bound': max(ratio, default=math.nan)}


def run_benchmark(scenario: SimScenario, config: Any,
                  params: EstimatorParams | None = None) -> dict[str, Any]:
    """Simulate the scenario once and score the three length sources on it."""
    params = params if params is not None else estimator_params(scenario)
    sim = WinchSimulator(config, scenario, seed=scenario.seed)
    est = LengthEstimator(config, params)
    stamps: list[float] = []
    truth: list[float] = []
    angles: list[float] = []
    lengths: list[float] = []
    layers: list[int] = []
    radii: list[float] = []
    nan = math.nan
    start = time.perf_counter()
    estimator_time = 0.0
    for s in sim.run():
        t0 = time.perf_counter()
        sample = est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
        estimator_time += time.perf_counter() - t0
        stamps.append(s.stamp)
        truth.append(s.true_length)
        angles.append(s.angle)
        layers.append(s.layer)
        radii.append(sim.drum.radius(s.layer))
        lengths.append(sample.length if sample is not None else nan)
    wall = time.perf_counter() - start
    t = np.array(stamps)
    true = np.array(truth)
    theta = np.array(angles)
    vernier = np.array(lengths)
    tracked = np.flatnonzero(np.isfinite(vernier))
    if tracked.size == 0:
        raise ConfigError('--scenario', f'{scenario.name}: the estimator never initialized')
    i0 = int(tracked[0])
    t, true, theta, vernier = t[i0:], true[i0:], theta[i0:], vernier[i0:]
    dtheta = theta - theta[0]
    dlength = true - true[0]
    nominal = true[0] + config.drum.radius * dtheta
    fitted_radius = float(np.dot(dtheta, dlength) / np.dot(dtheta, dtheta))
    fitted = true[0] + fitted_radius * dtheta
    errors = {'vernier': vernier - true, 'encoder_nominal': nominal - true,
              'encoder_fitted': fitted - true}
    c = est.counters
    result: dict[str, Any] = {
        'scenario': scenario.name,
        'vernier': stats(errors['vernier']),
        'encoder_nominal': stats(errors['encoder_nominal']),
        'encoder_fitted': {**stats(errors['encoder_fitted']), 'radius': fitted_radius},
        'events_used': c['events_used'], 'events_rejected': c['events_rejected'],
        'init_time': float(t[0]), 'duration': float(t[-1]),
        'samples': int(len(stamps)),
        'tracked_fraction': float(np.mean(np.isfinite(vernier))),
        'lost': c['lost'], 'layer_changes': c['layer_changes'],
        'sensor_failures': c['sensor_failures'], 'pulses_discarded': c['pulses_discarded'],
        'final_state': est.state.value,
        'final_strain': est.strain if est.strain is not None else nan,
        'strain_compensated': bool(est.strain_compensated),
        'sensor_health': est.sensor_health(),
        'travel': float(np.sum(np.abs(np.diff(true)))),
        'estimator_us_per_sample': 1e6 * estimator_time / max(1, len(stamps)),
        'wall_time': wall,
    }
    used = np.array([e.stamp for e in est.new_events if e.accepted])
    rows = crossings(t, np.array(layers)[i0:], true, errors['vernier'], np.array(radii)[i0:],
                     used)
    result['crossings'] = rows
    result['crossing_summary'] = crossing_summary(rows)
    result['_series'] = (t, errors)
    return result


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    config = load_config(scenario.config)
    result = run_benchmark(scenario, config)
    t, errors = result.pop('_series')
    if args.plot:
        from cable_vernier.plots_tracking import plot_errors
        plot_errors(args.plot, t, errors, f'{scenario.name}: length error against truth')
    if args.json:
        print_json(result)
        return 0
    print(f'scenario {scenario.name}: {result["duration"]:.0f} s, {result["travel"]:.0f} m of '
          f'cable moved, errors from the end of initialization at {result["init_time"]:.2f} s')
    print(f'{"":34}{"rms (mm)":>10}{"p99 (mm)":>10}{"max (mm)":>10}')
    for name, label in (('vernier', 'Vernier estimator'),
                        ('encoder_nominal', 'encoder, nominal radius'),
                        ('encoder_fitted', 'encoder, best constant radius')):
        row = result[name]
        print(f'{label:34}{1e3 * row["rms"]:10.2f}{1e3 * row["p99"]:10.2f}'
              f'{1e3 * row["max"]:10.2f}')
    print(f'events used {result["events_used"]}, rejected {result["events_rejected"]}; '
          f'lost {result["lost"]} times; tracked {100 * result["tracked_fraction"]:.1f} % of '
          f'the samples; sensors {", ".join(result["sensor_health"])}')
    cross = result['crossing_summary']
    if cross['first_crossings']:
        print(f'layer changes: {cross["first_crossings"]} first crossings, max '
              f'{1e3 * cross["first_max"]:.2f} mm; {cross["re_crossings"]} re-crossings, max '
              f'{1e3 * cross["recross_max"]:.2f} mm')
    return 0

"""Benchmark: each cable's EA refined online from its events (core/robot/strain_events.py),
in lockstep (bench_robot's loop: simulated time, no ROS), the configured EA 20 % off the
true one on every cable (+20 %, -20 %, ... alternately).

Three runs per robot and seed, side by side on the same seeds:

- ``refined``: every event the estimators accept goes to ``RobotMonitor.add_event`` (what
  cdpr_monitor does with ``vernier_events``); the predicted strains use the refined EA;
- ``configured``: no events: the predicted strains use the configured EA;
- ``true``: the monitor's EA set to the true one (what a perfect refinement would give).

Reported: the refined EA's error against the true one every ``--every`` s (and the
configured one's), each run's cable max / RMS (all of the run, and after the 6 s blend),
the false flags, and the refinement's status per cable.

    python bench/bench_stiffness.py [--robots cdpr4,cdpr8_6dof] [--seeds 1,2,3]
                                    [--duration 300] [--error 0.2] [--every 30]
"""
import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import numpy as np  # noqa: E402

import bench_robot  # noqa: E402
from cable_vernier.config_file import load_robot  # noqa: E402

MODES = ('refined', 'configured', 'true')


def run(robot_name, seed, duration, error, mode, every):
    robot = load_robot(robot_name)
    n = len(robot.cables)
    # bench_robot.run's truth: true EA = configured (1 + error (-1)^i)
    true_ea = robot.stiffness * (1.0 + error * (-1.0) ** np.arange(n))
    history = []
    state = {'next': every, 'set': False}

    def observer(i, sample, est, monitor, tt):
        events = est.pop_events()
        if mode == 'true' and not state['set']:
            state['set'] = True
            monitor.stiffness.k[:] = robot.stiffness / true_ea
            monitor.stiffness.var[:] = 1e-12
        if tt is None:
            return
        if mode == 'refined':
            for ev in events:
                if ev.accepted and math.isfinite(ev.theta):
                    monitor.add_event(i, ev.stamp, ev.theta, ev.nominal, ev.span, ev.layer,
                                      ev.sensor)
        if i == n - 1 and tt >= state['next']:
            state['next'] += every
            ea = monitor.stiffness.stiffness
            history.append({'t': round(tt, 2),
                            'ea_error': (ea / true_ea - 1.0).round(4).tolist(),
                            'relative_sigma': monitor.stiffness.relative_sigma.round(4)
                            .tolist()})
            state['monitor'] = monitor

    result = bench_robot.run(robot_name, seed, duration, stiffness_error=error,
                             observer=observer)
    monitor = state.get('monitor')
    out = {'winches': result['winches'], 'false_flags': result['false_flags'],
           'platform': {k: result['platform'][k] for k in ('position_rms', 'position_max',
                                                           'orientation_rms')},
           'ea_history': history}
    if monitor is not None:
        s = monitor.stiffness
        out['status'] = list(s.status)
        out['fits'] = [None if f is None else {'k': f.k, 'sigma': f.sigma, 'events': f.events,
                                               'dropped': f.dropped,
                                               'residual_sigma': f.residual_sigma}
                       for f in s.fits]
        out['ea_error_final'] = (s.stiffness / true_ea - 1.0).tolist()
        out['counters'] = dict(s.counters)
    out['ea_error_configured'] = (robot.stiffness / true_ea - 1.0).tolist()
    return out


def worst(runs, key):
    values = [w[key] for r in runs for w in r['winches'] if w[key] is not None]
    return max(values) if values else None


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--robots', default='cdpr4,cdpr8_6dof')
    parser.add_argument('--seeds', default='1,2,3')
    parser.add_argument('--duration', type=float, default=300.0)
    parser.add_argument('--error', type=float, default=0.2)
    parser.add_argument('--every', type=float, default=30.0)
    parser.add_argument('--modes', default=','.join(MODES))
    args = parser.parse_args()
    modes = args.modes.split(',')
    runs = {}
    summary = {}
    for robot in args.robots.split(','):
        runs[robot] = {}
        for seed in [int(s) for s in args.seeds.split(',')]:
            runs[robot][seed] = {
                m: run(robot, seed, args.duration, args.error, m, args.every) for m in modes}
            print(f'{robot} seed {seed} done', file=sys.stderr)
        by_mode = {m: [runs[robot][s][m] for s in runs[robot]] for m in modes}
        row = {}
        for m in modes:
            row[m] = {'cable_max': worst(by_mode[m], 'max'),
                      'cable_rms_max': worst(by_mode[m], 'rms'),
                      'cable_max_after_blend': worst(by_mode[m], 'max_after_blend'),
                      'cable_rms_after_blend_max': worst(by_mode[m], 'rms_after_blend'),
                      'false_flags': sum(r['false_flags'] for r in by_mode[m])}
        if 'refined' in modes:
            final = [np.abs(r['ea_error_final']) for r in by_mode['refined']
                     if 'ea_error_final' in r]
            configured = [np.abs(r['ea_error_configured']) for r in by_mode['refined']]
            row['ea_error'] = {
                'configured_mean': float(np.mean(configured)),
                'refined_mean': float(np.mean(final)) if final else None,
                'refined_max': float(np.max(final)) if final else None,
                'per_seed_refined_mean': [float(np.mean(f)) for f in final],
                'cables_closer_than_configured': int(sum(
                    int(np.sum(f < c - 1e-12)) for f, c in zip(final, configured))),
                'cables_refined': int(sum(s.startswith('refined') for r in by_mode['refined']
                                          for s in r.get('status', []))),
                'cables': int(sum(len(c) for c in configured))}
        summary[robot] = row
    print(json.dumps({'options': vars(args), 'summary': summary, 'runs': runs}, indent=1,
                     default=float))


if __name__ == '__main__':
    main()

"""Benchmark: the demo's robot in lockstep, without ROS, over several seeds: cable errors
with the stretch from statics, the platform pose error, a fault flagged, false flags, and
the identification travel with and without kinematic priors.

The same core classes as the live demo's nodes (WinchSimulator, LengthEstimator,
RobotMonitor, PlatformSimulation) and the same control law (``app.demo.cable_speed``),
stepped together at 100 Hz of simulated time, so the figures do not depend on how busy the
machine is (the live demo, one Python process, falls behind its inputs on a loaded
machine). What differs from the live demo: every winch is stamped at the same instants,
the estimators' sigma goes with every length, the priors reach the estimators one step
later, auto-init is the node's drive-until-identified loop (no stall checks), and while
the monitor has given no strain prediction for SETPOINT_AFTER s (its lengths not those of
one platform: during the blend from auto-init, or a flagged fault), each estimator is
given the statics at the pose the controller commands (``statics.setpoint_strains``,
every robot_sim tick; ``--no-setpoint-strain``: not, as the live demo today).

    python bench/bench_robot.py [--robot cdpr4] [--seeds 1,2,3] [--duration 45]
                                [--fault winch3:offset=0.02] [--fault-at 20]
                                [--no-strain-prior] [--no-length-prior]
                                [--reset winch2:20] [--prior-error M]
                                [--stiffness-online] [--no-setpoint-strain]

``--reset``: a winch forgets its length while the platform moves and identifies it again
(with the other cables fixing the pose, the monitor offers its predicted length); the
travel it needed and the error of its first length are reported.

``--stiffness-online``: beside each winch's estimator a second one on the same samples that
is given no strain prior (its strain is the events' alone: core/robot/stiffness.py) sends
its strain once a second to ``RobotMonitor.add_strain``, which refines each cable's EA and
predicts the strains with it; the EA found is reported against the true one.

Prints one JSON object: per seed the demo's JSON (winches, platform, faults, false_flags),
and a summary.
"""
import argparse
from dataclasses import replace
import json
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import numpy as np  # noqa: E402

from cable_vernier.app.demo import (cable_speed, DemoOptions, nominal_strains,  # noqa: E402
                                    parse_fault, STIFFNESS_ERROR)
from cable_vernier.config_file import load_config, load_robot  # noqa: E402
from cable_vernier.core.estimator import EstimatorParams, LengthEstimator  # noqa: E402
from cable_vernier.core.kinematics import Trajectory  # noqa: E402
from cable_vernier.core.robot import kinematics as K, statics  # noqa: E402
from cable_vernier.core.robot.monitor import RobotMonitor  # noqa: E402
from cable_vernier.core.robot.simulation import PlatformSimulation  # noqa: E402
from cable_vernier.core.simulator import SimScenario, WinchSimulator  # noqa: E402

RATE = 100.0
SETPOINT_AFTER = 0.5   # s without a prediction from the monitor: the setpoint's
BLEND = 6.0
TRUTH_FIT = 0.002     # m: true lengths fitted this well are those of one platform
GAIN = 2.0
RADIUS_ERROR = [0.004, -0.003, 0.002, -0.005]


def run(robot_name, seed, duration, fault=None, strain_prior=True, length_prior=True,
        init_velocity=4.0, init_timeout=40.0, max_travel=30.0, reset=None, prior_error=0.0,
        stiffness_online=False, stiffness_error=None,
        nominal_sigma=DemoOptions.nominal_strain_sigma, setpoint=True, observer=None):
    """``reset`` (winch, s of tracking): that winch's estimator forgets its length then
    and identifies it again while the platform moves; ``prior_error`` m is added to every
    length prior (a wrong prior on purpose). ``observer(i, sample, estimator, monitor, tt)``
    is called after each winch's sample has been given to its estimator (bench_stiffness)."""
    robot = load_robot(robot_name)
    config = load_config('paper29')
    n = len(robot.cables)
    exits, attach = robot.exits, robot.attachments
    path = Trajectory.around(robot.home, period=40.0)
    start = path.lengths(0.0, exits, attach)
    plat = PlatformSimulation(robot, [STIFFNESS_ERROR[i % 8] if stiffness_error is None
                                      else stiffness_error * (-1) ** i for i in range(n)])
    e0 = plat.update(K.Pose(path.position(0.0)))
    sims = [WinchSimulator(config, SimScenario.from_mapping({
        'initial_length': float(round(start[i], 4)), 'rate': RATE,
        'drum': {'radius_error': RADIUS_ERROR[i % 4]},
        'sensors': {'miss': 0.02, 'jitter': 0.002}, 'strain': {'static': float(e0[i])}},
        config), seed=seed + i + 1) for i in range(n)]
    params = EstimatorParams(coiled_at_zero=62.0, path_length=16.0,
                             prior_track_sigma=0.01 if length_prior else 0.0)
    nominal = nominal_strains(robot, K.Pose(path.position(0.0)),
                              nominal_sigma if strain_prior else 0.0)
    ests = [LengthEstimator(config, replace(
        params, strain_nominal=nominal[i][0], strain_nominal_sigma=nominal[i][1],
        init_refit_events=DemoOptions.init_refit_events)) for i in range(n)]
    # the events' own strain (no strain prior) for the EA refined online
    shadows = [LengthEstimator(config, params) for _ in range(n)] if stiffness_online else []
    strain_sent = [-math.inf] * n
    monitor = RobotMonitor(robot)
    radius = float(config.drum.radius)
    dt = 1.0 / RATE
    t = 0.0
    known = [False] * n
    init_start = [s.rho for s in sims]
    init_travel = [None] * n
    init_done = [False] * n
    prior_taken = [False] * n
    order = []
    truth_log, est_log = [], {i: [] for i in range(n)}
    log = {'raised': [], 'named': [], 'poses': [], 'monitor_strain': -math.inf,
           'setpoint_strains': 0}
    last_angle = [0.0] * n
    reset_index = robot.names.index(reset[0]) if reset is not None else None
    reidentified = {'travel': None, 'error': None, 'travel_so_far': 0.0, 'active': False}
    sign = [-1.0 if start[i] > 12.0 else 1.0 for i in range(n)]
    phase, track0 = 'init', None
    blend_from = None
    last_strain = -math.inf
    while True:
        if phase == 'init':
            if all(init_done) or t > init_timeout:
                phase, track0 = 'track', t
                blend_from = [s.rho for s in sims]
        elif t - track0 >= duration:
            break
        tt = None if track0 is None else t - track0
        if reset is not None and tt is not None and not reidentified['active'] \
                and reidentified['travel'] is None and tt >= reset[1]:
            ests[reset_index].reset()
            known[reset_index] = prior_taken[reset_index] = False
            reidentified['active'] = True
        t += dt
        if tt is not None and tt >= 0 and t - last_strain >= 0.1:     # robot_sim at 10 Hz
            last_strain = t
            strains = plat.update(K.Pose(path.position(tt)))
            for i, s in enumerate(sims):
                s.strain_input = float(strains[i])
            if setpoint and strain_prior and t - log['monitor_strain'] > SETPOINT_AFTER:
                # no prediction from a measured pose: the statics at the commanded one
                predicted = statics.setpoint_strains(robot, K.Pose(path.position(tt)))
                if predicted is not None:
                    log['setpoint_strains'] += 1
                    for i, est in enumerate(ests):
                        est.set_strain_prior(t, float(predicted[0][i]), float(predicted[1][i]))
        lengths = np.full(n, math.nan)
        for i, (sim, est) in enumerate(zip(sims, ests)):
            if phase == 'init':
                command = 0.0 if init_done[i] else sign[i] * init_velocity
            else:
                command = cable_speed(path, exits[i], attach[i], tt, BLEND, blend_from[i],
                                      sim.rho, GAIN) / radius
            before = sim.rho
            sample = sim.step(dt, command)
            last_angle[i] = sample.angle
            if i == reset_index and reidentified['active']:
                reidentified['travel_so_far'] += abs(sim.rho - before)
            out = est.on_encoder(sample.stamp, sample.angle)
            est.on_colours(sample.stamp, sample.rgb)
            if observer is not None:
                observer(i, sample, est, monitor, tt)
            if shadows:
                shadows[i].on_encoder(sample.stamp, sample.angle)
                shadows[i].on_colours(sample.stamp, sample.rgb)
                e, sigma = shadows[i].strain, shadows[i].strain_sigma
                if phase == 'track' and e is not None and sigma \
                        and sample.stamp - strain_sent[i] >= 1.0:
                    strain_sent[i] = sample.stamp
                    monitor.add_strain(i, sample.stamp, e, sigma)
            if out is not None:
                if phase == 'init' and not init_done[i]:
                    init_done[i] = True
                    init_travel[i] = abs(sim.rho - init_start[i])
                    order.append(i)
                known[i] = True
                if i == reset_index and reidentified['active']:
                    reidentified.update(active=False, travel=reidentified['travel_so_far'],
                                        error=out.length - sample.true_length)
                if phase == 'track':
                    est_log[i].append((tt, out.length - sample.true_length))
                value = out.length + (fault.error(tt) if fault is not None and tt is not None
                                      and robot.names[i] == fault.winch else 0.0)
                solution = monitor.add(i, sample.stamp, value, out.sigma)
                if solution is not None:
                    handle(solution, monitor, ests, last_angle, robot, strain_prior,
                           length_prior, prior_taken, known, log, tt, prior_error)
            elif phase == 'init' and not init_done[i] and \
                    abs(sim.rho - init_start[i]) > max_travel:
                init_done[i] = True
            lengths[i] = sample.true_length
        if phase == 'track':
            truth_log.append((tt, lengths.copy()))
    result = summarize(robot, est_log, truth_log, log, fault, init_travel, order)
    result['setpoint_strains'] = log['setpoint_strains']
    if stiffness_online:
        ea = monitor.stiffness.stiffness
        result['stiffness'] = [
            {'name': name, 'configured_error': float(robot.stiffness[i] / plat.true_stiffness[i]
                                                     - 1.0),
             'refined_error': float(ea[i] / plat.true_stiffness[i] - 1.0),
             'relative_sigma': float(monitor.stiffness.relative_sigma[i])}
            for i, name in enumerate(robot.names)]
        result['stiffness_counters'] = dict(monitor.stiffness.counters)
    if reset is not None:
        result['reidentified'] = {'winch': reset[0], 'at': reset[1],
                                  'travel': reidentified['travel'],
                                  'error': reidentified['error'],
                                  'prior_error': prior_error}
    return result


def handle(solution, monitor, ests, last_angle, robot, strain_prior, length_prior,
           prior_taken, known, log, tt, prior_error=0.0):
    """What the monitor node and the estimator nodes do with one solution."""
    watch = monitor.watch
    if tt is not None:
        if solution.raised:
            log['raised'].append(tt)
        if watch.flagged and watch.named is not None:
            log['named'].append((tt, robot.names[watch.named]))
        if solution.fk.determined:
            log['poses'].append((tt, solution.fk.pose.position, solution.fk.pose.orientation,
                                 solution.test.normalized, solution.fk.covariance))
    if strain_prior and solution.strains is not None:
        log['monitor_strain'] = solution.stamp
        for i, est in enumerate(ests):
            est.set_strain_prior(solution.stamp, solution.strains[i], solution.strain_sigmas[i])
    if length_prior:
        for i, (length, sigma) in solution.predicted.items():
            if not prior_taken[i] and not known[i]:
                prior_taken[i] = True
                ests[i].set_prior(length + prior_error, sigma, last_angle[i])


def summarize(robot, est_log, truth_log, log, fault, init_travel, order):
    winches = []
    for i, name in enumerate(robot.names):
        errors = np.array([e for _, e in est_log[i]])
        after = np.array([e for tt, e in est_log[i] if tt >= BLEND])
        winches.append({'name': name, 'initialized': init_travel[i] is not None,
                        'init_travel': init_travel[i],
                        'rms': float(np.sqrt(np.mean(errors ** 2))) if errors.size else None,
                        'max': float(np.max(np.abs(errors))) if errors.size else None,
                        'rms_after_blend': float(np.sqrt(np.mean(after ** 2)))
                        if after.size else None,
                        'max_after_blend': float(np.max(np.abs(after))) if after.size else None,
                        'samples': int(errors.size)})
    truth_t = np.array([tt for tt, _ in truth_log])
    truth_l = np.array([lengths for _, lengths in truth_log])
    # The true cables are those of one platform only once the blend has brought every one
    # to the path (a cable auto-init drove far may still be metres off at its end): the
    # platform and the flags are judged from 1 s (the flag's release) after the last pose
    # whose true lengths the forward kinematics cannot fit within TRUTH_FIT.
    truths, pose = [], None
    for tt, p, r, normalized, covariance in log['poses']:
        k = int(np.searchsorted(truth_t, tt - 1e-9))
        if tt < BLEND or k >= len(truth_t):
            continue
        fk = K.forward(robot, truth_l[k], np.full(len(robot.cables), 1e-3), start=pose)
        if not fk.determined or float(np.max(np.abs(fk.residuals))) > TRUTH_FIT:
            again = K.forward(robot, truth_l[k], np.full(len(robot.cables), 1e-3))
            fk = again if again.determined else fk
        fits = fk.determined and float(np.max(np.abs(fk.residuals))) <= TRUTH_FIT
        pose = fk.pose if fk.determined else pose
        truths.append((tt, fk if fits else None, p, r, normalized, covariance))
    misfits = [tt for tt, fk, *_ in truths if fk is None]
    judged_from = BLEND if not misfits else misfits[-1] + 1.0
    position, rotation, worst = [], [], 0.0
    bound_p, bound_r = [], []       # the fit's covariance: the Cramer-Rao bound at the sigmas
    for tt, fk, p, r, normalized, covariance in truths:
        if tt < judged_from or (fault is not None and tt >= fault.at):
            continue
        position.append(np.linalg.norm(p - fk.pose.position))
        rotation.append(np.linalg.norm(K.rotation_vector(r @ fk.pose.orientation.T)))
        worst = max([worst] + [abs(v) for v in normalized.values()])
        bound_p.append(np.trace(covariance[:3, :3]))
        bound_r.append(np.trace(covariance[3:, 3:]) if len(covariance) > 3 else 0.0)
    position, rotation = np.array(position), np.array(rotation)
    platform = {'position_rms': float(np.sqrt(np.mean(position ** 2))) if position.size
                else None,
                'position_max': float(position.max()) if position.size else None,
                'orientation_rms': float(np.sqrt(np.mean(rotation ** 2))) if rotation.size
                else None, 'worst_normalized_residual': worst,
                'position_rms_bound': float(np.sqrt(np.mean(bound_p))) if bound_p else None,
                'orientation_rms_bound': float(np.sqrt(np.mean(bound_r)))
                if bound_r and robot.dof == 6 else None,
                'judged_from': judged_from}
    raised = [tt for tt in log['raised'] if tt >= judged_from]
    faults = []
    if fault is not None:
        after = [tt for tt in raised if tt >= fault.at]
        faults.append({'winch': fault.winch, 'kind': fault.kind, 'value': fault.value,
                       'injected_at': fault.at, 'flagged_at': after[0] if after else None,
                       'named': any(name == fault.winch for tt, name in log['named']
                                    if tt >= fault.at)})
        raised = [tt for tt in raised if tt < fault.at]
    last = [init_travel[i] for i in order[-max(1, len(order) // 2):]]
    return {'winches': winches, 'platform': platform, 'faults': faults,
            'false_flags': len(raised),
            'identified_last_mean_travel': float(np.mean(last)) if last else None}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--robot', default='cdpr4')
    parser.add_argument('--seeds', default='1,2,3')
    parser.add_argument('--duration', type=float, default=45.0)
    parser.add_argument('--fault', default=None)
    parser.add_argument('--fault-at', type=float, default=20.0)
    parser.add_argument('--no-strain-prior', action='store_true')
    parser.add_argument('--no-length-prior', action='store_true')
    parser.add_argument('--reset', default=None, metavar='WINCH:S',
                        help='that winch forgets its length at S s of tracking')
    parser.add_argument('--prior-error', type=float, default=0.0, metavar='M')
    parser.add_argument('--stiffness-error', type=float, default=None, metavar='E',
                        help='true EA = configured (1 +E), (1 -E), ... alternately, instead '
                        'of the demo\'s errors')
    parser.add_argument('--no-setpoint-strain', action='store_true',
                        help='no strain predicted from the commanded pose while the monitor '
                        'has none (the live demo\'s behaviour today)')
    parser.add_argument('--stiffness-online', action='store_true',
                        help='refine each EA from the strain of the events alone')
    args = parser.parse_args()
    reset = None
    if args.reset:
        name, _, at = args.reset.partition(':')
        reset = (name, float(at))
    fault = parse_fault(args.fault, args.fault_at) if args.fault else None
    runs = {}
    for seed in [int(s) for s in args.seeds.split(',')]:
        runs[seed] = run(args.robot, seed, args.duration, fault, not args.no_strain_prior,
                         not args.no_length_prior, reset=reset, prior_error=args.prior_error,
                         stiffness_online=args.stiffness_online,
                         stiffness_error=args.stiffness_error,
                         setpoint=not args.no_setpoint_strain)
        print(f'seed {seed} done', file=sys.stderr)
    cable_max = [w['max'] for r in runs.values() for w in r['winches'] if w['max'] is not None]
    cable_rms = [w['rms'] for r in runs.values() for w in r['winches'] if w['rms'] is not None]
    after = [w['max_after_blend'] for r in runs.values() for w in r['winches']
             if w['max_after_blend'] is not None]
    after_rms = [w['rms_after_blend'] for r in runs.values() for w in r['winches']
                 if w['rms_after_blend'] is not None]
    summary = {'max_cable_error_max': max(cable_max), 'cable_rms_max': max(cable_rms),
               'max_cable_error_after_blend': max(after) if after else None,
               'cable_rms_after_blend_max': max(after_rms) if after_rms else None,
               'position_rms': [r['platform']['position_rms'] for r in runs.values()],
               'orientation_rms': [r['platform']['orientation_rms'] for r in runs.values()],
               'position_rms_bound': [r['platform']['position_rms_bound']
                                      for r in runs.values()],
               'orientation_rms_bound': [r['platform']['orientation_rms_bound']
                                         for r in runs.values()],
               'false_flags': sum(r['false_flags'] for r in runs.values()),
               'flagged_at': [f['flagged_at'] for r in runs.values() for f in r['faults']],
               'named': [f['named'] for r in runs.values() for f in r['faults']],
               'identified_last_mean_travel': [r['identified_last_mean_travel']
                                               for r in runs.values()],
               'reidentified': [r.get('reidentified') for r in runs.values()]}
    if args.stiffness_online:
        summary['stiffness_error_configured_max'] = max(
            abs(c['configured_error']) for r in runs.values() for c in r['stiffness'])
        summary['stiffness_error_refined'] = [
            max(abs(c['refined_error']) for c in r['stiffness']) for r in runs.values()]
    print(json.dumps({'options': vars(args), 'summary': summary, 'runs': runs}, indent=1,
                     default=float))


if __name__ == '__main__':
    main()

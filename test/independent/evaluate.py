"""Replay a bag of the independent winch model through the package's public command line
(`cable-vernier replay BAG --config --params --out --json`), read its output bag with the
official mcap reader, and score the lengths against the model's own truth."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from independent.bag_writer import EPOCH_NS

WRONG = 0.05        # m: a length further than this from the truth is a wrong length
SETTLED = 0.005     # m: the 5 mm target
APPROACH = 1.0      # m: a crossing's errors count from this far before the change
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}    # diagnostic_msgs/DiagnosticStatus


def replay_cli(bag: Path, config: Path, params: Path, out: Path) -> dict:
    """The package's public CLI in a subprocess (as a user runs it)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run(
        [sys.executable, '-m', 'cable_vernier.cli', 'replay', str(bag), '--config',
         str(config), '--params', str(params), '--out', str(out), '--json'],
        capture_output=True, text=True, env=env, timeout=600)
    if result.returncode != 0:
        raise RuntimeError(f'replay failed ({result.returncode}): {result.stderr.strip()}')
    return json.loads(result.stdout)


def read_outputs(out: Path, namespace: str = '/winch1') -> tuple[np.ndarray, np.ndarray, list]:
    """Stamps (s from the model's t = 0) and values of NS/cable_length, and the /diagnostics
    statuses as (stamp, {key: value}, message, level: OK / WARN / ERROR / STALE)."""
    stamps, lengths, diagnostics = [], [], []
    for name in sorted(out.glob('*.mcap')):
        with open(name, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _, channel, _, msg in reader.iter_decoded_messages(
                    topics=[f'{namespace}/cable_length', '/diagnostics']):
                if channel.topic == '/diagnostics':
                    for status in msg.status:
                        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                        values = {kv.key: kv.value for kv in status.values}
                        level = LEVELS.get(int.from_bytes(bytes(status.level), 'little')
                                           if isinstance(status.level, (bytes, bytearray))
                                           else int(status.level), '?')
                        diagnostics.append((stamp - EPOCH_NS * 1e-9, values, status.message,
                                            level))
                    continue
                ns = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
                stamps.append((ns - EPOCH_NS) * 1e-9)
                lengths.append(msg.position[0])
    order = np.argsort(stamps, kind='stable')
    return np.asarray(stamps)[order], np.asarray(lengths)[order], diagnostics


def crossings(run, start: float) -> list[dict]:
    """Every crossing of a layer change by the true length after `start` (s): its time,
    direction, whether it is the first of that change, and the physical bound on the error
    of a first crossing: |dr| / r x the travel from the change to the next true event."""
    found = []
    for index, change in enumerate(run.changes):
        side = np.sign(run.length - change['length'])
        where = np.flatnonzero((side[1:] != side[:-1]) & (side[1:] != 0))
        for n, i in enumerate(where):
            t = float(run.times[i + 1])
            later = run.events[run.events[:, 0] > t] if run.events.size else run.events
            travel = (abs(float(np.interp(later[0, 0], run.times, run.length))
                          - change['length']) if later.size else float('nan'))
            dr = abs(change['r_outer'] - change['r_inner'])
            found.append({'t': t, 'change': index, 'length': change['length'],
                          'direction': 'pay_out' if side[i + 1] > 0 else 'coil',
                          'nth': n, 'bound': dr / change['r_inner'] * travel,
                          'travel_to_event': travel})
    found.sort(key=lambda c: c['t'])
    return [c for c in found if c['t'] >= start]


def episodes(run, reports: list) -> list[dict]:
    """Each run of non-ok reports of one sensor, with the model's last glint on that sensor
    before it and whether the drum stood still then (|v| < 1 mm/s)."""
    found: list[dict] = []
    for stamp, key, value in reports:
        sensor = int(key.split('_')[1])
        same = [e for e in found if e['sensor'] == sensor and e['state'] == value
                and stamp - e['end'] <= 1.5]
        if same:
            same[-1]['end'] = stamp
            continue
        before = [t for t, s in run.glints if s == sensor and t <= stamp]
        glint = before[-1] if before else None
        still = (glint is not None
                 and abs(float(np.interp(glint, run.times, run.velocity))) < 1e-3)
        found.append({'sensor': sensor, 'state': value, 'start': stamp, 'end': stamp,
                      'last_glint': glint, 'glint_at_rest': still})
    return found


def score(run, stamps: np.ndarray, lengths: np.ndarray, diagnostics: list,
          report: dict) -> dict:
    winch = report['winches'][0]
    truth = np.interp(stamps, run.times, run.length)
    error = lengths - truth
    figures: dict = {'samples': int(stamps.size), 'initialized_at': winch['initialized_at'],
                     'cli_max': winch['max'], 'cli_rms': winch['rms']}
    if stamps.size == 0:
        figures['identified'] = False
        return figures
    figures['identified'] = True
    abs_err = np.abs(error)
    figures['max'] = float(abs_err.max())
    figures['rms'] = float(np.sqrt(np.mean(error ** 2)))
    figures['t_max'] = float(stamps[np.argmax(abs_err)])
    figures['length_at_max'] = float(truth[np.argmax(abs_err)])
    figures['wrong_samples'] = int(np.count_nonzero(abs_err > WRONG))
    # travel of the true cable from the identification to the last sample over 5 mm
    path = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(run.length)))])
    travel = np.interp(stamps, run.times, path) - np.interp(stamps[0], run.times, path)
    over = np.flatnonzero(abs_err > SETTLED)
    figures['settled_travel'] = float(travel[over[-1]]) if over.size else 0.0
    figures['init_travel'] = float(np.interp(stamps[0], run.times, path))
    figures['travel'] = float(travel[-1])
    # gaps in the published lengths (lost, or identification again)
    gaps = np.diff(stamps)
    step = np.median(gaps)
    figures['gaps'] = [{'t': float(stamps[i]), 'seconds': float(gaps[i])}
                       for i in np.flatnonzero(gaps > 20 * step)]
    # crossings of layer changes
    # crossings of layer changes: from when the truth came within APPROACH of the change
    # (a predicted change may be crossed early) to the next crossing, at most 10 s later
    rows = []
    cross = crossings(run, float(stamps[0]))
    for j, c in enumerate(cross):
        end = cross[j + 1]['t'] if j + 1 < len(cross) else run.times[-1]
        before = run.times < c['t']
        far = np.flatnonzero(before & (np.abs(run.length - c['length']) >= APPROACH))
        begin = max(run.times[far[-1]] if far.size else 0.0,
                    cross[j - 1]['t'] if j > 0 else 0.0)
        sel = (stamps >= begin) & (stamps < min(end, c['t'] + 10.0))
        c['max'] = float(abs_err[sel].max()) if sel.any() else None
        rows.append(c)
    figures['crossings'] = rows
    firsts = [c['max'] for c in rows if c['nth'] == 0 and c['max'] is not None]
    later = [c['max'] for c in rows if c['nth'] > 0 and c['max'] is not None]
    figures['first_crossing_max'] = max(firsts) if firsts else None
    figures['recrossing_max'] = max(later) if later else None
    # sensor health and the estimator's state from /diagnostics
    bad = []
    for stamp, values, _, _ in diagnostics:
        for key, value in values.items():
            if key.startswith('sensor_') and value != 'ok':
                bad.append((round(stamp, 1), key, value))
    last = diagnostics[-1][1] if diagnostics else {}
    figures['sensor_reports'] = bad
    figures['sensor_episodes'] = episodes(run, bad)
    figures['sensor_failures'] = int(last.get('estimator.sensor_failures', 0))
    figures['lost'] = int(last.get('estimator.lost', 0))
    figures['init_restarts'] = int(last.get('estimator.init_restarts', 0))
    figures['layer_geometry'] = last.get('estimator.layer_geometry')
    dropped = [(round(s, 1), m) for s, v, m, _ in diagnostics
               if v.get('estimator.layer_geometry') == 'dropped']
    figures['geometry_dropped_at'] = dropped[0][0] if dropped else None
    # the first status saying the stated mast and cable tolerances are wrong
    warned = [(round(s, 1), level, v['estimator.calibration_warning'])
              for s, v, _, level in diagnostics if v.get('estimator.calibration_warning')]
    figures['calibration_warning'] = warned[0] if warned else None
    reasons = []
    for _, values, _, _ in diagnostics:
        reason = values.get('estimator.reason', '')
        if reason and reason not in reasons:
            reasons.append(reason)
    figures['reasons'] = reasons
    return figures


def evaluate(variant, seed: int, folder: Path, short: bool = False, rate: float = 400.0
             ) -> dict:
    """Simulate, write, replay and score one bag."""
    from independent.bag_writer import write_bag
    from independent.scenarios import build, write_files
    drum, mast, run = build(variant, seed, short=short, rate=rate)
    folder = Path(folder) / f'{variant.name}_{seed}'
    bag = write_bag(folder / 'bag', run)
    config, params = write_files(variant, folder)
    out = folder / 'out'
    report = replay_cli(bag, config, params, out)
    stamps, lengths, diagnostics = read_outputs(out)
    figures = score(run, stamps, lengths, diagnostics, report)
    figures.update({'variant': variant.name, 'seed': seed, 'duration': float(run.times[-1]),
                    'changes': [round(c['length'], 3) for c in run.changes],
                    'sensor_offsets_mm': np.round(mast.sensor_offsets * 1e3, 2).tolist(),
                    'mark_error_max_mm': round(float(np.abs(mast.mark_errors).max()) * 1e3, 2)})
    return figures

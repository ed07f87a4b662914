"""Robust filter against a colour-only oracle on the same noisy streams, same run.

The competitors that survive longest are the true length shifted by whole marks
(L0 + j*dc): they predict every event at the same travel on the same sensor, so only the
colours separate them. The oracle knows which detections are spurious, knows the timing
is exact and has only those shifts as competitors (equal prior mass, inside the physical
range); it declares when the posterior of the truth reaches 1 - alpha. It is not a strict
lower bound (it ignores the ends of the cable and the absence of events, which the filter
uses), but if the filter is not slower than it, the distance is set by the colour
information, not by slack in the filter's likelihood.

Prints one JSON object: per geometry, the mean distance of the robust filter and of the
oracle (noisy data 5 % misread, 5 % miss, 1 % spurious; seed 0; 10..50 m step 0.1 m; alpha
1e-6).
"""
from __future__ import annotations

from fractions import Fraction
import json
import math
import time

import numpy as np

from cable_vernier.config_file import load_config
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization import (RobustFilter, RobustParams, StreamNoise,
                                               Stream, run_trial, simulate_events,
                                               tables_for, trial_rng, wrong_tolerance)

SEQ = '12312112213222323313111333212'
NOISE = StreamNoise(0.05, 0.05, 0.01)
ALPHA = 1e-6


def oracle_distance(cfg: WinchConfig, length: float, stream: Stream) -> float | None:
    t = tables_for(cfg)
    p_ok = math.log(1 - NOISE.misread)
    p_bad = math.log(NOISE.misread / (t.colours - 1))
    shifts = np.array([j for j in range(-t.marks, t.marks + 1)
                       if j and 0 <= length + j * t.dc <= t.rho_max])
    llr = np.zeros(shifts.size)      # log-likelihood of the truth minus that of the shift
    rho = t.rho
    for event in stream.events:
        if event.spurious:
            continue
        index = np.nonzero((np.abs(rho - event.true_length) < 1e-6)
                           & (t.sensor == event.sensor))[0]
        if index.size == 0:
            continue
        mark = int(t.mark[index[0]])
        truth = p_ok if event.colour == t.sequence[mark - 1] else p_bad
        other = mark - shifts           # the mark a shift of j marks says it is
        exists = (other >= 1) & (other <= t.marks)
        colours = t.sequence[np.clip(other - 1, 0, t.marks - 1)]
        shift = np.where(colours == event.colour, p_ok, p_bad)
        llr += np.where(exists, truth - shift, 30.0)
        if float(np.exp(-llr).sum()) <= ALPHA / (1 - ALPHA):
            return event.along
    return None


def compare(name: str, cfg: WinchConfig) -> dict:
    lengths = np.arange(10.0, 50.0 + 1e-9, 0.1)
    filt = RobustFilter(cfg, RobustParams(misread=NOISE.misread, miss=NOISE.miss,
                                          spurious=NOISE.spurious, alpha=ALPHA))
    tolerance = wrong_tolerance(cfg)
    robust, oracle, wrong = [], [], 0
    start = time.perf_counter()
    for i, length in enumerate(lengths):
        stream = simulate_events(cfg, float(length), noise=NOISE, rng=trial_rng(0, i))
        result = run_trial(filt, stream, float(length), tolerance)
        wrong += result.wrong
        if result.identified:
            robust.append(result.distance)
        found = oracle_distance(cfg, float(length), stream)
        if found is not None:
            oracle.append(found)
    return {'geometry': name, 'lengths': int(lengths.size),
            'robust': {'mean': round(float(np.mean(robust)), 4), 'identified': len(robust),
                       'wrong': wrong},
            'oracle': {'mean': round(float(np.mean(oracle)), 4), 'identified': len(oracle)},
            'ratio': round(float(np.mean(robust)) / float(np.mean(oracle)), 4),
            'seconds': round(time.perf_counter() - start, 2)}


def main() -> None:
    geometries = [('dc 2, dm 1.6, 6 sensors',
                   WinchConfig.from_geometry(SEQ, 2, Fraction('1.6'), sensors=6)),
                  ('paper29', load_config('paper29')), ('paper40', load_config('paper40')),
                  ('paper29_designed', load_config('paper29_designed')),
                  ('paper29_4colours', load_config('paper29_4colours'))]
    print(json.dumps({'bench': 'init_bound', 'alpha': ALPHA,
                      'results': [compare(name, cfg) for name, cfg in geometries]}))


if __name__ == '__main__':
    main()

"""``sensors.keyed_passages``: a mark passage's noise (jitter, miss, ...) is drawn for that
passage, not from the stream the per-step RGB noise also draws from, so a simulator that
rests a few more steps before moving sees every mark where the other sees it."""
import numpy as np

from cable_vernier.config_file import load_config
from cable_vernier.core.simulator import SimScenario, WinchSimulator


def mark_centres(keyed, rest_steps):
    config = load_config('paper29')
    scenario = SimScenario.from_mapping({'initial_length': 20.0, 'sensors': {
        'jitter': 0.005, 'miss': 0.2, 'keyed_passages': keyed}}, config)
    sim = WinchSimulator(config, scenario, seed=3)
    for _ in range(rest_steps):
        sim.step(0.01, 0.0)
    background = np.array(scenario.sensors.background, dtype=float)
    rows = []
    for _ in range(3000):                     # 30 s paying out at 2 rad/s
        sample = sim.step(0.01, 2.0)
        lit = np.linalg.norm(sample.rgb.astype(float) - background, axis=1) > 60.0
        rows.append((sample.true_length, lit))
    centres = {}
    for k in range(rows[0][1].size):
        lengths = [length for length, lit in rows if lit[k]]
        # a passage = a run of lit samples; its centre in cable length
        runs, current = [], []
        for length, lit in rows:
            if lit[k]:
                current.append(length)
            elif current:
                runs.append(np.mean(current))
                current = []
        centres[k] = np.round(runs, 3).tolist()
        assert lengths
    return centres


def largest_shift(a, b):
    """The largest move of a mark between two runs (inf when a passage came or went)."""
    if any(len(a[k]) != len(b[k]) for k in a):
        return np.inf
    return max(max(abs(x - y) for x, y in zip(a[k], b[k])) for k in a if a[k])


def test_keyed_passages_do_not_depend_on_the_steps_before():
    # (the per-step RGB noise still moves an edge by a sample: 1 mm of cable here)
    assert largest_shift(mark_centres(True, 0), mark_centres(True, 37)) <= 0.0015
    # the stream the RGB noise shares: resting 37 steps moves the marks (jitter 5 mm) or
    # changes which passages are missed
    assert largest_shift(mark_centres(False, 0), mark_centres(False, 37)) > 0.004

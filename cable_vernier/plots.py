"""PNG plots of the design toolkit (adapter over the core; headless Agg backend).

- ``plot_delta_vs_rho``: Δρ between successive events against the cable length ρ, one panel
  per geometry (the paper's Fig. 2).
- ``plot_mean_variance``: mean and sample variance of Δρ against dm for one dc (Fig. 3),
  with the mean travel since the last event (the optimizer's default ranking figure).
"""
from __future__ import annotations

from fractions import Fraction
import os
from typing import Iterable, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (after selecting the headless backend)
import numpy as np  # noqa: E402

from cable_vernier.core.events import EventTable  # noqa: E402
from cable_vernier.core.optimize import Sweep  # noqa: E402


def _save(fig, path: str | os.PathLike) -> str:
    directory = os.path.dirname(os.fspath(path))
    if directory:
        os.makedirs(directory, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return os.fspath(path)


def _fmt(value: Fraction | float) -> str:
    return f'{float(value):.6g}'


def plot_delta_vs_rho(tables: Sequence[EventTable], path: str | os.PathLike,
                      titles: Sequence[str] | None = None) -> str:
    """Fig. 2: each step Δρ drawn at the length ρ where it ends, one panel per table."""
    fig, axes = plt.subplots(1, len(tables), figsize=(6.0 * len(tables), 4.2), squeeze=False)
    for n, (ax, table) in enumerate(zip(axes[0], tables)):
        rho = table.distinct_metres()
        steps = np.diff(rho)
        ax.plot(rho[1:], steps, '.', markersize=4, color='tab:blue')
        ax.vlines(rho[1:], 0, steps, linewidth=0.4, color='tab:blue', alpha=0.5)
        ax.axhline(table.mean_delta, color='tab:red', linewidth=1,
                   label=f'mean {table.mean_delta:.4f} m')
        title = titles[n] if titles else (
            f'dm {_fmt(table.dm)}, dc {_fmt(table.dc)}, {table.marks} marks, '
            f'{table.sensors} sensors')
        ax.set_title(title, fontsize=10)
        ax.set_xlabel('cable length ρ (m)')
        ax.set_ylabel('Δρ to the previous event (m)')
        ax.set_ylim(0, max(float(table.dm), float(steps.max()) if steps.size else 1) * 1.05)
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper center', fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_mean_variance(sweep: Sweep, path: str | os.PathLike,
                       highlight: Iterable[Fraction] = (), title: str | None = None) -> str:
    """Fig. 3: mean (left axis) and variance (right axis) of Δρ against dm."""
    dm = sweep.dm_metres()
    fig, ax = plt.subplots(figsize=(8.0, 4.5))
    ax.plot(dm, sweep.mean, '-', color='tab:blue', linewidth=1.2, label='mean Δρ')
    ax.plot(dm, sweep.travel, '--', color='tab:green', linewidth=1.0,
            label='mean travel since the last event')
    ax.set_xlabel('sensor spacing dm (m)')
    ax.set_ylabel('mean Δρ, mean travel (m)', color='tab:blue')
    ax.tick_params(axis='y', colors='tab:blue')
    ax.grid(True, alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(dm, sweep.variance, '-', color='tab:orange', linewidth=1.2, label='variance Δρ')
    ax2.set_ylabel('variance of Δρ (m²)', color='tab:orange')
    ax2.tick_params(axis='y', colors='tab:orange')
    for value in highlight:
        i = sweep.index_of(value)
        if i is None:
            continue
        ax.axvline(float(value), color='grey', linestyle=':', linewidth=1)
        ax.annotate(f'dm {_fmt(value)}', (float(value), float(sweep.mean[i])),
                    textcoords='offset points', xytext=(4, 6), fontsize=8)
    # Sensor-count boundaries h/k inside the sweep.
    counts = np.unique(sweep.sensors)
    if counts.size > 1:
        for k in counts[1:]:
            edge = float(sweep.height) / int(k)
            if dm[0] < edge < dm[-1]:
                ax.axvline(edge, color='black', linewidth=0.5, alpha=0.3)
    ax.set_title(title or f'Δρ against dm: dc {_fmt(sweep.dc)}, {sweep.marks} marks, '
                 f'h {_fmt(sweep.height)}', fontsize=10)
    lines = ax.get_lines()[:2] + ax2.get_lines()[:1]
    ax.legend(lines, [str(line.get_label()) for line in lines], loc='upper left', fontsize=9)
    fig.tight_layout()
    return _save(fig, path)

"""Plots of the initialization evaluation (matplotlib, Agg): the paper's Fig. 4 and the
alpha trade-off curve. An adapter: the numbers come from cable_vernier.core.initialization."""
from __future__ import annotations

from typing import Sequence

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cable_vernier.core.initialization import TrialResult  # noqa: E402


def per_length(results: Sequence[TrialResult]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean distance and events per initial length over the identified trials."""
    by: dict[float, list[TrialResult]] = {}
    for r in results:
        by.setdefault(round(r.initial_length, 9), []).append(r)
    lengths = np.array(sorted(by))
    dist = np.array([np.mean([r.distance for r in by[x] if r.identified] or [np.nan])
                     for x in lengths])
    events = np.array([np.mean([r.events for r in by[x] if r.identified] or [np.nan])
                       for x in lengths])
    return lengths, dist, events


def plot_fig4(results: Sequence[TrialResult], path: str, title: str) -> None:
    """Left: cable moved until identification against the initial length; right: number of
    sensor events needed (means over trials when there are several per length)."""
    lengths, dist, events = per_length(results)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    left.plot(lengths, dist, '.', markersize=2)
    left.set_xlabel('initial cable length rho (m)')
    left.set_ylabel('cable moved until identified (m)')
    right.plot(lengths, events, '.', markersize=2, color='tab:orange')
    right.set_xlabel('initial cable length rho (m)')
    right.set_ylabel('sensor events needed')
    wrong = [r.initial_length for r in results if r.wrong]
    if wrong:
        left.plot(wrong, np.zeros(len(wrong)), 'rx', label='wrong declaration')
        left.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_tradeoff(alphas: Sequence[float], distances: Sequence[float],
                  identified: Sequence[float], path: str, title: str) -> None:
    """Mean identification distance (and identified fraction) against alpha."""
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogx(alphas, distances, 'o-')
    ax.set_xlabel('alpha (declare when posterior >= 1 - alpha)')
    ax.set_ylabel('mean cable moved until identified (m)')
    ax.invert_xaxis()
    other = ax.twinx()
    other.semilogx(alphas, [100 * f for f in identified], 's--', color='tab:green')
    other.set_ylabel('identified within the travel limit (%)', color='tab:green')
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)

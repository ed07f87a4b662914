"""Plot of the tracking benchmark (matplotlib, Agg): length error against time for the
Vernier estimator and the two encoder-only baselines. An adapter: the numbers come from
``cable_vernier.commands.benchmark``."""
from __future__ import annotations

from typing import Mapping

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

LABELS = {'vernier': 'Vernier estimator', 'encoder_nominal': 'encoder, nominal radius',
          'encoder_fitted': 'encoder, best constant radius (hindsight)'}


def plot_errors(path: str, t: np.ndarray, errors: Mapping[str, np.ndarray], title: str) -> None:
    """Top: the three errors (m); bottom: the Vernier estimator alone (mm)."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    for name, error in errors.items():
        top.plot(t, error, linewidth=0.8, label=LABELS.get(name, name))
    top.set_ylabel('length error (m)')
    top.legend(loc='best', fontsize=8)
    top.grid(True, alpha=0.3)
    top.set_title(title)
    bottom.plot(t, 1000.0 * errors['vernier'], linewidth=0.6, color='tab:blue')
    bottom.set_ylabel('Vernier error (mm)')
    bottom.set_xlabel('time (s)')
    bottom.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

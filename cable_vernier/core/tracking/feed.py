"""A batch of inputs through one estimator: a driver loop over ``on_encoder`` /
``on_colours`` (then the events popped after each), no second implementation."""
from __future__ import annotations

from typing import Any

import numpy as np

from cable_vernier.core.tracking.outputs import FeedResult, LengthSample, VernierEvent


def feed(est: Any, kinds: Any, stamps: Any, refs: Any, angles: Any,
         rows: Any) -> FeedResult:
    """Inputs in their processing order, one by one through the estimator ``est`` (a
    LengthEstimator; not imported here: it imports this module).

    Input ``i`` is an encoder sample when ``kinds[i] == 0`` (angle ``angles[refs[i]]``),
    else a colour reading (``rows[refs[i]]``: one (sensors, 3) RGB or (sensors,) id row;
    ``rows`` an array of rows, or a list when they differ).
    """
    kind_list = np.asarray(kinds).tolist()
    stamp_list = np.asarray(stamps, dtype=np.float64).tolist()
    ref_list = np.asarray(refs, dtype=np.int64).tolist()
    angle_list = angles.tolist() if isinstance(angles, np.ndarray) else angles
    on_encoder = est.on_encoder
    on_colours = est.on_colours
    pop_events = est.pop_events
    index: list[int] = []
    samples: list[LengthSample] = []
    events: list[tuple[int, list[VernierEvent]]] = []
    for i, (kind, stamp, ref) in enumerate(zip(kind_list, stamp_list, ref_list)):
        if kind == 0:
            sample = on_encoder(stamp, angle_list[ref])
            if sample is not None:
                index.append(i)
                samples.append(sample)
        else:
            on_colours(stamp, rows[ref])
        popped = pop_events()
        if popped:
            events.append((i, popped))
    columns = np.array(samples, dtype=np.float64).reshape(-1, 4)
    return FeedResult(np.array(index, dtype=np.int64), columns[:, 0], columns[:, 1],
                      columns[:, 2], columns[:, 3], events)

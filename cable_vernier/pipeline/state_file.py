"""The estimator node's state file: what a restart starts from (JSON, written atomically).

``{"cable_name", "length", "radius", "angle", "stamp", "drum", "calibration"}``: the last
known length (m, null once forgotten), the drum radius (m) and encoder angle (rad) it went
with, what the layer model learned of the drum (``LayerModel.export``) and the learned
sensor offsets and mark errors (null unless learned). Read back at start-up as the
warm-start prior, which the events must confirm before anything is published.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any


class StateFileError(ValueError):
    """The file is unreadable or its values are not a state (the node ignores it)."""


def read_state(path: Path, estimator: Any) -> tuple[float, float, bool] | None:
    """Load what the file holds into ``estimator`` (the calibration, the drum model) and
    return (length, angle, drum_restored) for the warm start, None when it holds no length.
    ``drum_restored`` is False when the drum model was learned on another drum (or its
    entry is damaged): it is learned again."""
    try:
        state = json.loads(path.read_text(encoding='utf-8'))
        if state.get('calibration') and estimator.calibration.enabled:
            # newer than any calibration file: learned since
            estimator.calibration.load(state['calibration'])
        length, radius, angle = state['length'], state['radius'], state['angle']
        if length is None:
            return None
        for name, value in (('length', length), ('radius', radius), ('angle', angle)):
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f'{name} is {value!r}')
        if length <= 0 or radius <= 0:
            raise ValueError('length and radius must be positive')
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise StateFileError(str(exc)) from exc
    drum = state.get('drum')
    try:
        restored = not isinstance(drum, dict) or bool(estimator.layers.restore(drum))
    except (KeyError, TypeError, ValueError, IndexError):
        restored = False            # a damaged drum entry: learned again, the length kept
    return float(length), float(angle), restored


class StateWriter:
    """Writes the state when it changed (``write``); the text goes to a temporary file that
    replaces the state file, so a crash never leaves half a file."""

    def __init__(self, path: Path, cable_name: str) -> None:
        self.path = path
        self.cable_name = cable_name
        self.last: tuple | None = None

    def write(self, estimator: Any, length: float | None, angle: float | None,
              stamp: float) -> None:
        """Raises OSError when the file cannot be written."""
        radius = estimator.radius if length is not None else None
        drum = estimator.layers.export()
        calibration = estimator.calibration
        pairs = calibration.pairs if calibration.enabled else None
        key = (length, radius, angle if length is not None else None,
               json.dumps(drum, sort_keys=True), pairs)
        if key == self.last:
            return
        text = json.dumps({'cable_name': self.cable_name, 'length': key[0], 'radius': key[1],
                           'angle': key[2], 'stamp': stamp, 'drum': drum,
                           'calibration': calibration.to_dict() if pairs else None})
        temporary = self.path.with_name(self.path.name + '.tmp')
        temporary.write_text(text + '\n', encoding='utf-8')
        os.replace(temporary, self.path)
        self.last = key

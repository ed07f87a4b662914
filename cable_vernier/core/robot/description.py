"""The robot description: per winch the cable's exit point and attachment, the platform.

``RobotDescription.from_mapping`` takes the plain mapping a YAML loader gives (the core reads
no files; ``cable_vernier.config_file.load_robot`` reads one). Keys: doc/robot.md.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
import math
from typing import Any, Mapping, Sequence

import numpy as np

from cable_vernier.core.errors import ConfigError

TRANSLATIONAL = 'translational'     # 3 DOF: the platform translates, never turns
POSE = 'pose'                       # 6 DOF: position and orientation
MODELS = {TRANSLATIONAL: 3, POSE: 6}


@dataclass(frozen=True)
class CableSpec:
    name: str                   # the winch's namespace
    exit: np.ndarray            # A_i, world frame, m
    attachment: np.ndarray      # b_i, platform frame, m
    stiffness: float            # EA, N (configured)
    stiffness_sigma: float      # relative uncertainty of EA
    path_length: float          # m of cable from the drum to A_i, stretched with the rest


@dataclass(frozen=True)
class RobotDescription:
    name: str
    model: str
    cables: tuple[CableSpec, ...]
    mass: float                 # kg
    centre_of_mass: np.ndarray  # platform frame, m
    home: np.ndarray            # position (3,) the forward kinematics starts from
    tension_min: float          # N
    tension_max: float          # N
    gravity: float = 9.81       # m/s^2, along -z
    geometry_sigma: float = 0.0     # m, of each exit and attachment point (per length)
    max_tilt: float = 0.5           # rad: a 6-DOF pose turned more from home is refused

    @property
    def dof(self) -> int:
        return MODELS[self.model]

    @cached_property
    def names(self) -> list[str]:
        return [c.name for c in self.cables]

    @cached_property
    def exits(self) -> np.ndarray:
        return np.array([c.exit for c in self.cables])

    @cached_property
    def attachments(self) -> np.ndarray:
        return np.array([c.attachment for c in self.cables])

    @cached_property
    def stiffness(self) -> np.ndarray:
        return np.array([c.stiffness for c in self.cables])

    @cached_property
    def fixed_orientation(self) -> 'RobotDescription':
        """This robot with the platform's orientation held at identity (3 DOF): where a
        6-DOF forward kinematics without a start begins."""
        from dataclasses import replace
        return replace(self, model=TRANSLATIONAL)

    def index(self, name: str) -> int:
        for i, c in enumerate(self.cables):
            if c.name == name:
                return i
        raise KeyError(name)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], name: str = 'robot') -> 'RobotDescription':
        if not isinstance(data, Mapping):
            raise ConfigError('robot', 'must be a mapping')
        unknown = set(data) - {'name', 'model', 'gravity', 'geometry_sigma', 'platform',
                               'tension', 'winches'}
        if unknown:
            raise ConfigError(sorted(unknown)[0], 'unknown key')
        model = data.get('model', TRANSLATIONAL)
        if model not in MODELS:
            raise ConfigError('model', f'must be one of {sorted(MODELS)} (got {model!r})')
        platform = _mapping(data, 'platform', {'mass', 'centre_of_mass', 'home', 'max_tilt'})
        tension = _mapping(data, 'tension', {'min', 'max'})
        winches = data.get('winches')
        if not isinstance(winches, Sequence) or isinstance(winches, (str, bytes)) \
                or not winches:
            raise ConfigError('winches', 'must be a non-empty list')
        cables = []
        for i, w in enumerate(winches):
            key = f'winches[{i}]'
            if not isinstance(w, Mapping):
                raise ConfigError(key, 'must be a mapping')
            extra = set(w) - {'name', 'exit', 'attachment', 'stiffness', 'stiffness_sigma',
                              'path_length'}
            if extra:
                raise ConfigError(f'{key}.{sorted(extra)[0]}', 'unknown key')
            wname = w.get('name')
            if not isinstance(wname, str) or not wname:
                raise ConfigError(f'{key}.name', 'must be a non-empty string')
            cables.append(CableSpec(
                name=wname, exit=_vector(w.get('exit'), f'{key}.exit'),
                attachment=_vector(w.get('attachment', [0, 0, 0]), f'{key}.attachment'),
                stiffness=_number(w.get('stiffness'), f'{key}.stiffness', low=0.0),
                stiffness_sigma=_number(w.get('stiffness_sigma', 0.1),
                                        f'{key}.stiffness_sigma', low=0.0, closed=True),
                path_length=_number(w.get('path_length', 0.0), f'{key}.path_length',
                                    low=0.0, closed=True)))
        names = [c.name for c in cables]
        if len(set(names)) != len(names):
            raise ConfigError('winches', f'names must be unique (got {names})')
        dof = MODELS[model]
        if len(cables) < dof:
            raise ConfigError('winches', f'a {model} platform needs at least {dof} cables '
                              f'(got {len(cables)})')
        t_min = _number(tension.get('min', 10.0), 'tension.min', low=0.0, closed=True)
        t_max = _number(tension.get('max', 1e5), 'tension.max', low=t_min)
        exits = np.array([c.exit for c in cables])
        home = platform.get('home')
        return cls(name=str(data.get('name', name)), model=model, cables=tuple(cables),
                   mass=_number(platform.get('mass'), 'platform.mass', low=0.0),
                   centre_of_mass=_vector(platform.get('centre_of_mass', [0, 0, 0]),
                                          'platform.centre_of_mass'),
                   home=(_vector(home, 'platform.home') if home is not None
                         else exits.mean(axis=0) - [0.0, 0.0, 0.5 * np.ptp(exits[:, 2]) + 1.0]),
                   tension_min=t_min, tension_max=t_max,
                   gravity=_number(data.get('gravity', 9.81), 'gravity', low=0.0, closed=True),
                   geometry_sigma=_number(data.get('geometry_sigma', 0.0), 'geometry_sigma',
                                          low=0.0, closed=True),
                   max_tilt=_number(platform.get('max_tilt', 0.5), 'platform.max_tilt',
                                    low=0.0))

    def fit_sigmas(self, sigmas: np.ndarray) -> np.ndarray:
        """The sigma each length carries into the fit: its own and the geometry's."""
        return np.sqrt(np.asarray(sigmas, dtype=float) ** 2 + self.geometry_sigma ** 2)


def _mapping(data: Mapping[str, Any], key: str, known: set[str]) -> Mapping[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise ConfigError(key, 'must be a mapping')
    extra = set(value) - known
    if extra:
        raise ConfigError(f'{key}.{sorted(extra)[0]}', 'unknown key')
    return value


def _number(value: Any, key: str, low: float | None = None, closed: bool = False) -> float:
    if isinstance(value, str):      # YAML 1.1 reads 1.0e6 (no sign in the exponent) as text
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(key, f'must be a number (got {value!r})')
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(key, f'must be finite (got {value!r})')
    if low is not None and (value < low or (value == low and not closed)):
        raise ConfigError(key, f'must be {">=" if closed else ">"} {low:g} (got {value!r})')
    return value


def _vector(value: Any, key: str) -> np.ndarray:
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)) or len(value) != 3:
        raise ConfigError(key, f'must be a list of 3 numbers (got {value!r})')
    return np.array([_number(v, f'{key}[{i}]') for i, v in enumerate(value)])

"""The interface every initialization filter has (``InitFilter``) and what it reports.

A filter is fed, in time order, the odometry ``travel`` (signed change of the cable length
since the filter started, m: negative while coiling) and sensor events (sensor 1..kmax,
colour id, travel at the event). ``length() = initial_length() + travel``. The paper's
filters have no error model: their ``sigma() = event_sigma + odometry_sigma_rel *
|travel - anchor_travel|`` (a detection's position error plus 1 % of the travel since the
identifying event).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization.tables import check_travel, tables_for


@dataclass(frozen=True)
class Hypothesis:
    """One candidate: current cable length, posterior probability, next predicted event
    (rho, sensor, colour) in the current direction of motion (None: none predicted)."""

    length: float
    probability: float
    next_event: tuple[float, int, int] | None


class InitFilter(ABC):
    """Common interface of the initialization filters (see the module docstring)."""

    method = 'base'

    def __init__(self, config: WinchConfig) -> None:
        self.config = config
        self.tables = tables_for(config)
        self.reset()

    @abstractmethod
    def reset(self) -> None:
        """Forget everything: travel 0 is the current position."""

    def on_odometry(self, travel: float) -> None:
        """Travel (m, signed change of the cable length since the start) from the encoder."""
        self.motion(check_travel(travel))

    def motion(self, travel: float) -> None:
        """What the paper's filters do with a (checked) travel: they override this."""
        raise NotImplementedError

    @abstractmethod
    def on_event(self, travel: float, sensor: int, colour: int) -> None:
        """A mark centre seen by ``sensor`` (1-based) with ``colour`` at odometry ``travel``."""

    @property
    @abstractmethod
    def identified(self) -> bool:
        """A length has been declared (and not contradicted since)."""

    @property
    @abstractmethod
    def failed(self) -> bool:
        """No hypothesis explains the events: the length is unidentified, never guessed."""

    @abstractmethod
    def initial_length(self) -> float | None:
        """The identified length at travel 0, else None."""

    @abstractmethod
    def hypotheses(self) -> list[Hypothesis]:
        """Alive hypotheses, most probable first."""

    def length(self) -> float | None:
        """The identified current length (at the latest travel), else None."""
        start = self.initial_length()
        return None if start is None else start + self.travel

    # Used by sigma() of the paper's filters, which have no error model of their own.
    event_sigma = 0.005
    odometry_sigma_rel = 0.01

    def sigma(self) -> float | None:
        """Standard deviation of ``length()``, m (None until identified): a detection's
        position error plus 1 % of the travel since the identifying event."""
        if not self.identified:
            return None
        return self.event_sigma + self.odometry_sigma_rel * abs(self.travel - self.anchor_travel)

    anchor_travel: float = 0.0

    travel: float = 0.0

    def check_sensor(self, sensor: int) -> int:
        if isinstance(sensor, bool) or int(sensor) != sensor:
            raise ValueError(f'sensor must be an integer (got {sensor!r})')
        value = int(sensor)
        if not 1 <= value <= self.tables.sensors:
            raise ValueError(f'sensor {value} is not in 1..{self.tables.sensors}')
        return value

"""Error classes of the core."""


class VernierError(Exception):
    """Base class of every error the core raises on purpose."""


class ConfigError(VernierError, ValueError):
    """An invalid configuration value; ``key`` names it (dotted path)."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f'{key}: {message}')
        self.key = key
        self.message = message

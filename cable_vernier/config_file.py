"""Load a winch configuration from a YAML file (adapter: the core reads no files)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError


def package_config_dir() -> Path:
    """config/ of the source tree, or share/cable_vernier/config of an installed package."""
    here = Path(__file__).resolve().parent
    source = here.parent / 'config'
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('cable_vernier')) / 'config'
    except Exception:  # noqa: BLE001 - any lookup failure means: not installed with ament
        return source


def resolve_config_path(name: str | os.PathLike) -> Path:
    """A path as given, or a name such as ``paper29`` looked up in the package's config/."""
    path = Path(name)
    if path.exists():
        return path
    for candidate in (package_config_dir() / path, package_config_dir() / f'{path}.yaml'):
        if candidate.exists():
            return candidate
    raise ConfigError(str(name), 'no such configuration file')


def read_yaml(path: str | os.PathLike) -> Any:
    resolved = resolve_config_path(path)
    try:
        with open(resolved, encoding='utf-8') as f:
            return yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ConfigError(str(resolved), f'not valid YAML: {exc}'.replace('\n', ' ')) from None
    except OSError as exc:
        raise ConfigError(str(resolved), f'cannot read: {exc.strerror}') from None


def load_config(path: str | os.PathLike) -> WinchConfig:
    data = read_yaml(path)
    if data is None:
        raise ConfigError(str(path), 'empty file')
    try:
        return WinchConfig.from_mapping(data, name=Path(path).stem)
    except ConfigError as exc:
        raise ConfigError(f'{Path(path).name}: {exc.key}', exc.message) from None

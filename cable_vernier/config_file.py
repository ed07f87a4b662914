"""Load a winch configuration from a YAML file (adapter: the core reads no files)."""
from __future__ import annotations

from dataclasses import replace
import os
from pathlib import Path
from typing import Any, TYPE_CHECKING

import yaml

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError

if TYPE_CHECKING:
    from cable_vernier.core.simulator import SimScenario
    from cable_vernier.core.robot.description import RobotDescription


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


def load_mapping(path: str | os.PathLike, from_mapping: Any) -> Any:
    """``from_mapping(data, name=stem)`` of a YAML file; an empty file, or a bad key (named
    with the file), is a ConfigError."""
    data = read_yaml(path)
    if data is None:
        raise ConfigError(str(path), 'empty file')
    try:
        return from_mapping(data, name=Path(path).stem)
    except ConfigError as exc:
        raise ConfigError(f'{Path(path).name}: {exc.key}', exc.message) from None


def load_config(path: str | os.PathLike) -> WinchConfig:
    return load_mapping(path, WinchConfig.from_mapping)


def load_scenario(path: str | os.PathLike) -> 'SimScenario':
    """A simulator scenario (config/scenarios/*.yaml, or a path), validated against its winch.

    Names resolve as ``paper29_60m`` -> config/scenarios/paper29_60m.yaml. The winch
    configuration named by the scenario's ``config`` key is loaded too (``load_config``), so
    the drum values not given default to it; its resolved path is kept in ``config``.
    """
    from cable_vernier.core.simulator import SimScenario

    name = Path(path)
    try:
        resolved = resolve_config_path(path)
    except ConfigError:
        resolved = resolve_config_path(Path('scenarios') / name)
    data = read_yaml(resolved)
    if not isinstance(data, dict):
        raise ConfigError(str(resolved), 'a scenario must be a mapping')
    config_name = data.get('config', 'paper29')
    if not isinstance(config_name, str) or not config_name:
        raise ConfigError(f'{resolved.name}: config', 'must be a configuration name or path')
    config_path = resolve_config_path(config_name)
    config = load_config(config_path)
    try:
        scenario = SimScenario.from_mapping({**data, 'config': str(config_path)}, config)
    except ConfigError as exc:
        raise ConfigError(f'{resolved.name}: {exc.key}', exc.message) from None
    if not data.get('name'):
        scenario = replace(scenario, name=resolved.stem)
    return scenario


def load_robot(path: str | os.PathLike) -> 'RobotDescription':
    """A robot description file (doc/robot.md): a path, or a name in config/robots/."""
    from cable_vernier.core.robot.description import RobotDescription
    name = Path(path)
    if not name.exists() and not name.suffix and len(name.parts) == 1:
        path = Path('robots') / name
    return load_mapping(path, RobotDescription.from_mapping)

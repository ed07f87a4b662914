"""The one builder of diagnostic_msgs/DiagnosticStatus, for rclpy's message classes (nodes,
CAN bridge) and rosbags' (replay) alike: the classes are given, the text is made here."""
from __future__ import annotations

from typing import Any, Mapping

OK, WARN, ERROR, STALE = 0, 1, 2, 3   # diagnostic_msgs/DiagnosticStatus levels


def format_value(value: Any) -> str:
    """A diagnostic value as text (diagnostic_msgs/KeyValue): None is empty, floats .9g."""
    if value is None:
        return ''
    if isinstance(value, float):
        return f'{value:.9g}'
    return str(value)


def diagnostic_status(status_class: Any, key_value_class: Any, level: int, name: str,
                      message: str, hardware_id: str, values: Mapping[str, Any],
                      level_as_bytes: bool = True) -> Any:
    """A DiagnosticStatus of ``status_class`` with its values as ``key_value_class`` items.

    rclpy's message wants the level as one byte (``bytes([level])``); rosbags' an int."""
    return status_class(level=bytes([level]) if level_as_bytes else level, name=name,
                        message=message, hardware_id=hardware_id,
                        values=[key_value_class(key=k, value=format_value(v))
                                for k, v in values.items()])

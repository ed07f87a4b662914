"""sim → CAN → bridge → estimator: the nodes that put a CAN bus between simulated winches and
their estimators (``cable-vernier demo --via can``, bring-up, tests).

``build_can_path(winches)`` takes what would be given to winch_sim nodes — each winch's
namespace and sim parameters — and returns instead one ``CanSimNode`` per winch (same
parameters, devices on the bus, winch id = its position in the list) and one ``can_bridge``
node serving all of them, which publishes ``/<namespace>/joint_states`` and
``/<namespace>/color_readings`` and takes ``/<namespace>/drum_velocity_command`` exactly as
the winch_sim nodes did. The estimators need no change. The bus is python-can's virtual
interface within the process unless ``interface``/``channel`` say otherwise.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Sequence
import uuid

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.app.bringup import create_nodes
from cable_vernier.can.bridge_node import CanBridgeNode
from cable_vernier.can.codec import WINCH_ID_SPAN
from cable_vernier.can.sim_node import CANOPEN_DRIVE_BASE, CANOPEN_ENCODER_BASE, CanSimNode
from cable_vernier.core.errors import ConfigError
from rclpy.node import Node
from rclpy.parameter import Parameter

SIM_DEFAULTS = {'config_file': 'paper29', 'drum_joint': 'drum', 'frame_id': 'mast'}


def build_can_path(winches: Sequence[tuple[str, dict[str, Any]]], interface: str = 'virtual',
                   channel: str | None = None, bridge_parameters: dict[str, Any] | None = None,
                   protocol: str = 'dbc', **node_kwargs: Any) -> list[Node]:
    """CanSimNode per winch (in its namespace) then the can_bridge node (namespace '/').

    ``winches``: (namespace such as '/winch1' or 'winch1', winch_sim parameters) per winch.
    ``channel``: default a fresh virtual channel name, so two demos never share a bus.
    ``protocol``: 'dbc' (every device on the DBC) or 'canopen' (CiA 406 encoder at node-ID
    0x40 + winch id, CiA 402 drive at 0x50 + winch id, the colour board on the DBC).
    ``node_kwargs`` (e.g. ``context=``) go to every node. All nodes are destroyed if one
    fails to start (ConfigError naming the parameter).
    """

    if not winches:
        raise ConfigError('winches', 'at least one winch')
    if len(winches) > WINCH_ID_SPAN:
        raise ConfigError('winches', f'at most {WINCH_ID_SPAN} winches on one bus')
    channel = channel or f'cable_vernier-{uuid.uuid4().hex[:8]}'
    nodes: list[Node] = []
    names, config_files = [], []
    drum_joint = frame_id = None
    try:
        for winch_id, (namespace, params) in enumerate(winches):
            own = {'can.heartbeat_period': 0.5, **params, 'can.interface': interface,
                   'can.channel': channel, 'can.winch_id': winch_id, 'can.protocol': protocol}
            nodes.append(CanSimNode(namespace='/' + namespace.strip('/'),
                                    parameter_overrides=[Parameter(k, value=v)
                                                         for k, v in own.items()],
                                    **node_kwargs))
            names.append(namespace.strip('/'))
            config_files.append(str(params.get('config_file', SIM_DEFAULTS['config_file'])))
            for key in ('drum_joint', 'frame_id'):
                value = params.get(key, SIM_DEFAULTS[key])
                previous = drum_joint if key == 'drum_joint' else frame_id
                if previous is not None and value != previous:
                    raise ConfigError(key, 'one bridge publishes one drum_joint / frame_id '
                                      f'for all its winches ({previous!r} vs {value!r})')
                if key == 'drum_joint':
                    drum_joint = value
                else:
                    frame_id = value
        bridge = {'interface': interface, 'channel': channel, 'bitrate': 0,
                  'winches': names, 'winch_ids': list(range(len(names))),
                  'config_files': config_files, 'drum_joint': drum_joint,
                  'frame_id': frame_id,
                  # simulated devices share a loaded Python process: their heartbeats jitter
                  # (0.5 s period, silent after 2.5 s)
                  'heartbeat_tolerance': 5.0}
        if protocol == 'canopen':
            count = len(names)
            bridge.update({'canopen_encoder_ids': [CANOPEN_ENCODER_BASE + i for i in range(count)],
                           'canopen_drive_ids': [CANOPEN_DRIVE_BASE + i for i in range(count)],
                           'canopen_heartbeat_period': 0.5})
        bridge.update(bridge_parameters or {})
        nodes.append(CanBridgeNode(namespace='/', parameter_overrides=[
            Parameter(k, value=v) for k, v in bridge.items()], **node_kwargs))
    except Exception:
        for node in nodes:
            node.destroy_node()
        raise
    return nodes


def create_nodes_via_can(spec: Any, interface: str = 'virtual', channel: str | None = None,
                         protocol: str = 'dbc', **node_kwargs: Any) -> list[Node]:
    """A bring-up spec (``cable_vernier.app.bringup.BringupSpec``) run with its simulated
    winches behind a CAN bus: the estimators as ``create_nodes`` makes them, then
    ``build_can_path`` for every winch that has a simulator (its ``common`` + ``sim``
    parameters). Winches without a simulator keep their estimator only."""
    estimators = create_nodes(replace(spec, winches=[replace(w, sim=None)
                                                     for w in spec.winches]), **node_kwargs)
    simulated = [(w.name, {**spec.common, **w.sim}) for w in spec.winches
                 if w.sim is not None]
    if not simulated:
        return estimators
    try:
        return estimators + build_can_path(simulated, interface=interface, channel=channel,
                                           protocol=protocol, **node_kwargs)
    except Exception:
        for node in estimators:
            node.destroy_node()
        raise

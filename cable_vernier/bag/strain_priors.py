"""Replay of a bag's ``strain_prior`` topics: what cdpr_monitor told each winch, given to
that winch's estimator as the live node gave it.

A bag recorded from a live run with the monitor (``cable-vernier bag record --all``) holds
``NS/strain_prior`` beside the winch's inputs. The node and replay both hand each prediction
to the winch pipeline's ``StrainPriorGate`` (``pipeline.strain_prior``), which gives it to
the estimator just before the first input stamped more than ``STRAIN_PRIOR_DELAY`` (0.1 s)
after it: by stamps, so replay gives the node's lengths to the bit, whatever the order in
which the recorder got the messages. The exception is a prediction the node got later than
that (``late_strain_priors`` in its diagnostics and in the replay report): the node gave it
at once, and replay gives it where the bag has it, which can be some inputs off; the lengths
then differ by the prediction's change times (length + path_length) and a little after.

``Replay`` calls ``attach`` once (routes), ``convert`` per block and ``feed`` per message.
"""
from __future__ import annotations

from typing import Any

from cable_vernier.bag.replay_blocks import BAD, Converted, TopicBlock, UNDECODABLE
from cable_vernier.pipeline.strain_prior import COUNTERS, strain_prior_of, strain_prior_values

NAME = 'strain_prior'
JOINT_STATE = 'sensor_msgs/msg/JointState'
USE = 'strain'          # the use of the topic in Replay.routes


def topic_of(namespace: str) -> str:
    return f'{namespace}/{NAME}' if namespace != '/' else f'/{NAME}'


def attach(replay: Any) -> None:
    """Route every winch's strain_prior topic that the bag holds (as a JointState) to it;
    its counters join the winch's (the report's ``counters``)."""
    topics = replay.bag.topics
    for w in replay.winches:
        topic = topic_of(w.namespace)
        info = topics.get(topic)
        if info is None or info.msgtype != JOINT_STATE:
            continue
        replay.routes.setdefault(topic, []).append((w, USE))
        for key in COUNTERS:
            w.pipeline.counters.setdefault(key, 0)


def convert(block: TopicBlock) -> Converted:
    """(stamp, strain, sigma) of every message of the block, or the reason (status BAD)."""
    status, result, header = block.columns()
    for layout in block.layouts:
        position, _, effort = layout.fields[4]
        positions = layout.float64(*position).tolist()
        efforts = layout.float64(*effort).tolist()
        for k, (i, sec, nanosec) in enumerate(zip(layout.index.tolist(), layout.sec.tolist(),
                                                  layout.nanosec.tolist())):
            result[i] = strain_prior_values(sec, nanosec, positions[k], efforts[k])
    for i, msg in block.messages:
        result[i] = strain_prior_of(msg)
    for i, value in enumerate(result):
        if isinstance(value, str) and status[i] != UNDECODABLE:
            status[i] = BAD
    return Converted(status, result, header)


def feed(w: Any, status: int, result: Any) -> None:
    """One strain_prior message of winch ``w``, at its place in the bag (an undecodable one
    is counted by the replay before)."""
    w.pipeline.strain_gate.add(result, w.pipeline.last_stamp)

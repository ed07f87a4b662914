"""The estimator node's inputs: taken as serialized (CDR) bytes and decoded by replay's
decoders; and the middleware event handlers kept to what the node itself must report.

rclpy's deserialization builds its message classes field by field through checked setters
(about 30 us per JointState or Image on this machine, more than the estimator's own work on
them). The node subscribes joint_states and color_readings raw (``raw=True``, rclpy's public
API) and decodes them with ``bag.fast_cdr``'s decoders, the ones replay uses: rosbags'
message classes, with the field names of rclpy's, so the same conversions
(``pipeline.conversions``) give the same numbers. What those decoders do not recognise
exactly goes to rclpy's ``deserialize_message``, as before.

rclpy gives every publisher and subscription two event handlers by default (incompatible
QoS, incompatible type), and its executor rebuilds its wait set with every handler on each
wake-up: on this machine each one costs about 5 us per wake-up, more than a subscription.
The node keeps the incompatible-QoS warning where it alone can tell: on its two inputs (a
sensor driver publishing best effort to a reliable subscription is a common mistake, and
the node would only see silence). Elsewhere the other side warns with its own handlers
(rclpy's and rclcpp's defaults): our outputs, the priors and the drive fault.
"""
from __future__ import annotations

import functools
from typing import Any, Callable

from cable_vernier.bag.fast_cdr import fast_decoder
from cable_vernier.bag.io import jazzy_typestore, with_fallback
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import qos_policy_name_from_kind
from rclpy.serialization import deserialize_message


def input_decoder(msg_class: Any, msgtype: str) -> Callable[[bytes], Any]:
    """CDR bytes -> a message of ``msgtype`` (e.g. 'sensor_msgs/msg/JointState'): fast_cdr's
    (rosbags' classes), else rclpy's ``msg_class`` deserialized by rclpy."""
    generic = functools.partial(deserialize_message, message_type=msg_class)
    fast = fast_decoder(msgtype, jazzy_typestore())
    return generic if fast is None else with_fallback(fast, generic)


def no_publisher_events() -> PublisherEventCallbacks:
    """For a publisher: no event handler (the subscribers warn)."""
    return PublisherEventCallbacks(use_default_callbacks=False)


def no_subscription_events() -> SubscriptionEventCallbacks:
    """For a subscription whose publishers warn themselves."""
    return SubscriptionEventCallbacks(use_default_callbacks=False)


def input_events(logger: Any, topic: str) -> SubscriptionEventCallbacks:
    """For an input: only the incompatible-QoS handler, with rclpy's default warning."""
    def incompatible(event: Any) -> None:
        logger.warn(f"New publisher discovered on topic '{topic}', offering incompatible QoS. "
                    'No messages will be received from it. Last incompatible policy: '
                    f'{qos_policy_name_from_kind(event.last_policy_kind)}')
    return SubscriptionEventCallbacks(incompatible_qos=incompatible,
                                      use_default_callbacks=False)

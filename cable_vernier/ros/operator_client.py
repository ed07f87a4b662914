"""An operator's client of the winch estimators: find them on the graph, call their
``~/auto_init`` or ``~/reset`` (std_srvs/Trigger) all at once, follow each winch while its
drum moves (its ``cable_length`` and its ``/diagnostics`` status) and collect the answers.

Used by ``cable-vernier auto-init`` and ``cable-vernier reset``. One rclpy context of its own
(so it can run in a process that has others), no rclpy signal handlers (Ctrl-C reaches the
caller as KeyboardInterrupt while the context is still valid, so pending auto-inits can be
aborted). Discovery is confined like every other process of the package
(``cable_vernier.ros``: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set). Times here are
the operator's wall clock (time.monotonic): this node stamps nothing.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import os
import time
from typing import Callable, Iterable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

TRIGGER_TYPE = 'std_srvs/srv/Trigger'
NODE_NAME = 'winch_estimator'
# Diagnostic values shown as progress (the estimator's names).
PROGRESS_KEYS = ('state', 'hypotheses_alive', 'auto_init_travel', 'auto_init_waiting',
                 'length')


def node_path(namespace: str, node_name: str = NODE_NAME) -> str:
    """The fully qualified estimator node of a namespace: ``winch1`` -> /winch1/winch_estimator.

    A fully qualified node name (ending in /NODE_NAME) is taken as it is."""
    ns = '/' + namespace.strip().strip('/')
    if ns.rsplit('/', 1)[-1] == node_name:
        return ns
    return ns.rstrip('/') + '/' + node_name


def namespace_of(path: str) -> str:
    return path.rsplit('/', 1)[0] or '/'


@dataclass
class WinchCall:
    """One winch's call and what was seen of it."""

    node: str                        # /winch1/winch_estimator
    found: bool = False              # its service matched
    success: bool | None = None      # None: no answer (yet)
    message: str = ''
    timed_out: bool = False
    aborted: str = ''                # the ~/reset answer when the call was aborted
    elapsed: float | None = None     # s from the call to the answer
    lengths: int = 0                 # cable_length messages received during the call
    last_length: float | None = None
    status: dict | None = None       # latest /diagnostics values of the estimator
    status_message: str = ''

    @property
    def namespace(self) -> str:
        return namespace_of(self.node)

    def progress(self) -> str:
        """One short phrase: where this winch is."""
        if self.success is not None:
            return 'done' if self.success else 'failed'
        s = self.status or {}
        state = s.get('state', '')
        if not state:
            return 'waiting for its diagnostics'
        if s.get('auto_init_waiting') == 'True':
            return 'waiting for a winch driver'
        parts = [state]
        if state == 'initializing' and s.get('hypotheses_alive'):
            parts.append(f'{s["hypotheses_alive"]} hypotheses alive')
        travel = s.get('auto_init_travel')
        if travel:
            try:
                parts.append(f'{float(travel):.2f} m moved')
            except ValueError:
                pass
        if self.last_length is not None:
            parts.append(f'{self.last_length:.3f} m')
        return ', '.join(parts)

    def as_dict(self) -> dict:
        return {'node': self.node, 'namespace': self.namespace, 'found': self.found,
                'success': bool(self.success), 'message': self.message,
                'timed_out': self.timed_out, 'aborted': self.aborted or None,
                'elapsed': None if self.elapsed is None else round(self.elapsed, 3),
                'lengths_received': self.lengths, 'last_length': self.last_length}


@dataclass
class Calls:
    """The entities of one call_all: a client per winch (and a ~/reset client per winch to
    abort an auto-init), progress subscriptions."""

    calls: list[WinchCall]
    by_node: dict[str, WinchCall]
    service: str
    clients: dict = field(default_factory=dict)
    aborts: dict = field(default_factory=dict)
    subscriptions: list = field(default_factory=list)


class OperatorClient:
    """A node of its own calling the estimators' services; use as a context manager."""

    def __init__(self, node_name: str = NODE_NAME) -> None:
        self.node_name = node_name
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        # No parameter, type-description or rosout entities: the node only calls and listens
        # (and so its SROS2 profile names nothing that depends on its name).
        self.node = rclpy.create_node(
            f'cable_vernier_operator_{os.getpid()}', context=self.context,
            start_parameter_services=False, enable_rosout=False,
            parameter_overrides=[Parameter('start_type_description_service', value=False)])
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> 'OperatorClient':
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)

    def spin_for(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if until is not None and until():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return until() if until is not None else True

    # --- discovery ----------------------------------------------------------------------

    def estimators(self) -> list[str]:
        """Nodes named ``node_name`` that offer ``~/auto_init`` as std_srvs/Trigger now."""
        found = []
        for name, ns in self.node.get_node_names_and_namespaces():
            if name != self.node_name:
                continue
            path = (ns.rstrip('/') + '/' + name)
            try:
                services = self.node.get_service_names_and_types_by_node(name, ns)
            except Exception:  # noqa: BLE001 - the node left the graph meanwhile
                continue
            if any(s == f'{path}/auto_init' and TRIGGER_TYPE in types for s, types in services):
                found.append(path)
        return sorted(set(found))

    def discover(self, seconds: float) -> list[str]:
        """Every estimator seen within ``seconds`` (discovery takes about a second; other
        hosts can take longer, so the whole time is waited)."""
        seen: set[str] = set()

        def look() -> bool:
            seen.update(self.estimators())
            return False
        self.spin_for(seconds, look)
        return sorted(seen)

    # --- calls --------------------------------------------------------------------------

    def open_calls(self, nodes: Iterable[str], service: str, follow: bool = False) -> Calls:
        """The clients (and progress subscriptions) of one call of ``service`` on ``nodes``."""
        calls = [WinchCall(node) for node in nodes]
        cs = Calls(calls, {c.node: c for c in calls}, service)
        cs.clients = {c.node: self.node.create_client(Trigger, f'{c.node}/{service}')
                      for c in calls}
        if service == 'auto_init':      # matched beforehand: no discovery wait when needed
            cs.aborts = {c.node: self.node.create_client(Trigger, f'{c.node}/reset')
                         for c in calls}
        if follow:
            cs.subscriptions.append(self.node.create_subscription(
                DiagnosticArray, '/diagnostics', lambda m: self.on_diagnostics(m, cs.by_node),
                100))
            for c in calls:
                # Only the latest length is shown: best effort, a short queue.
                cs.subscriptions.append(self.node.create_subscription(
                    JointState, f'{c.namespace.rstrip("/")}/cable_length',
                    lambda m, c=c: self.on_length(m, c), qos_profile_sensor_data))
        return cs

    def close_calls(self, cs: Calls) -> None:
        for sub in cs.subscriptions:
            self.node.destroy_subscription(sub)
        for client in [*cs.clients.values(), *cs.aborts.values()]:
            self.node.destroy_client(client)

    def call_all(self, nodes: Iterable[str], service: str, timeout: float,
                 discovery: float, follow: bool = False,
                 on_answer: Callable[[WinchCall], None] | None = None,
                 on_progress: Callable[[float, list[WinchCall]], None] | None = None,
                 progress_period: float = 1.0) -> list[WinchCall]:
        """Call ``NODE/service`` on every node at once and wait up to ``timeout`` s for the
        answers (after up to ``discovery`` s for the services to match). ``follow``
        subscribes each winch's cable_length and /diagnostics for the progress.

        An auto-init still unanswered at the timeout (or on Ctrl-C) moves a drum: it is
        aborted with ``~/reset``, which stops the drum, rather than left running."""
        cs = self.open_calls(nodes, service, follow)
        calls, clients, by_node = cs.calls, cs.clients, cs.by_node

        def report(c: WinchCall) -> None:
            if on_answer is not None:
                on_answer(c)
        try:
            self.spin_for(discovery, lambda: all(
                cl.service_is_ready() for cl in [*clients.values(), *cs.aborts.values()]))
            futures = {}
            start = time.monotonic()
            for c in calls:
                c.found = clients[c.node].service_is_ready()
                if c.found:
                    futures[c.node] = clients[c.node].call_async(Trigger.Request())
                else:
                    c.success = False
                    c.message = (f'not found: no {c.node}/{service} service on the graph '
                                 f'after {discovery:g} s')
                    report(c)
            next_progress = start + progress_period

            def collect() -> bool:
                for node, future in list(futures.items()):
                    if future.done():
                        del futures[node]
                        self.answered(by_node[node], future, start)
                        report(by_node[node])
                return not futures
            why = f'timed out after {timeout:g} s'
            try:
                while not collect():
                    now = time.monotonic()
                    if now - start > timeout:
                        break
                    if on_progress is not None and now >= next_progress:
                        next_progress = now + progress_period
                        on_progress(now - start, calls)
                    self.executor.spin_once(timeout_sec=0.02)
            except KeyboardInterrupt:
                self.give_up(cs, futures, start, 'interrupted', report)
                raise
            self.give_up(cs, futures, start, why, report)
            return calls
        finally:
            self.close_calls(cs)

    def answered(self, c: WinchCall, future, start: float) -> None:
        c.elapsed = time.monotonic() - start
        try:
            answer = future.result()
        except Exception as exc:  # noqa: BLE001 - the call itself failed
            c.success, c.message = False, f'call failed: {type(exc).__name__}: {exc}'
            return
        c.success, c.message = bool(answer.success), answer.message

    def give_up(self, cs: Calls, futures: dict, start: float, why: str,
                report: Callable[[WinchCall], None], abort_timeout: float = 5.0) -> None:
        """Mark the unanswered calls; abort those that move a drum (``cs.aborts``)."""
        pending = [cs.by_node[n] for n in futures]
        clients, aborts = cs.clients, cs.aborts
        for c in pending:
            clients[c.node].remove_pending_request(futures.pop(c.node))
            c.success, c.timed_out = False, True
            c.elapsed = time.monotonic() - start
            c.message = why
        resets = {c.node: aborts[c.node].call_async(Trigger.Request())
                  for c in pending if c.node in aborts and aborts[c.node].service_is_ready()}
        self.spin_for(abort_timeout, lambda: all(f.done() for f in resets.values()))
        for c in pending:
            if c.node in aborts:
                future = resets.get(c.node)
                if future is None or not future.done():
                    c.aborted = '~/reset not answered: the drum stops by the estimator\'s ' \
                        'own limits (auto_init.timeout) and the driver\'s command timeout'
                else:
                    answer = future.result()
                    c.aborted = answer.message if answer.success else \
                        f'~/reset failed: {answer.message}'
                c.message += f'; aborted with ~/reset: {c.aborted}'
            report(c)

    # --- progress -----------------------------------------------------------------------

    @staticmethod
    def on_diagnostics(msg: DiagnosticArray, by_node: dict) -> None:
        for status in msg.status:
            # The estimator names its status '<node>: cable length'.
            c = by_node.get(status.name.split(': ', 1)[0])
            if c is not None:
                c.status = {kv.key: kv.value for kv in status.values
                            if kv.key in PROGRESS_KEYS}
                c.status_message = status.message

    @staticmethod
    def on_length(msg: JointState, c: WinchCall) -> None:
        if c.success is None and msg.position:
            c.lengths += 1
            c.last_length = float(msg.position[0])

"""The bridge's CANopen path on a real rclpy graph and python-can's virtual bus: simulated
CiA 406 encoder and CiA 402 drive (canopen.LocalNode) -> can_bridge -> winch_estimator.

Auto-init walks the drive's state machine; the stop on every exit path; a drive fault during
auto-init fails it with the drive's reason and only the reset service clears it; an encoder
reboot mid-run withholds joint_states until the estimator forgot its length (never a wrong
length); a heartbeat that stops goes to /diagnostics; start-up errors name both values."""
import uuid

import can
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from cable_vernier.app.can_path import build_can_path
from cable_vernier.can import cia402
from cable_vernier.core.errors import ConfigError

SIM = {'rate': 100.0}
ESTIMATOR = {'auto_init.velocity': 8.0, 'auto_init.timeout': 20.0, 'diagnostics_period': 0.2,
             'auto_init.stall_timeout': 3.0}


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def device_status(diagnostics, device):
    for msg in reversed(diagnostics):
        for s in msg.status:
            if s.name.endswith(f'winch1/{device}'):
                return s.level, s.message, {kv.key: kv.value for kv in s.values}
    return None


def graph(ros, bridge_parameters=None):
    from cable_vernier.ros.estimator_node import EstimatorNode
    nodes = build_can_path([('/winch1', SIM)], protocol='canopen', context=ros.context,
                           bridge_parameters={'canopen_heartbeat_period': 0.1,
                                              'heartbeat_tolerance': 3.0,
                                              'diagnostics_period': 0.2,
                                              **(bridge_parameters or {})})
    estimator = EstimatorNode(namespace='/winch1', context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in ESTIMATOR.items()])
    for node in nodes + [estimator]:
        ros.executor.add_node(node)
    return nodes[0], nodes[1], estimator


def auto_init(ros, probe):
    client = probe.create_client(Trigger, 'winch_estimator/auto_init')
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    assert spin_until(ros.executor, future.done, 40.0), 'auto_init did not answer'
    return future.result()


def test_auto_init_reboot_and_exit_over_canopen():
    with RosContext() as ros:
        sim, bridge, estimator = graph(ros)
        probe = ros.node('probe', namespace='/winch1')
        truths, lengths, joints, diagnostics = [], [], [], []
        probe.create_subscription(JointState, 'true_cable_length', truths.append, 1000)
        probe.create_subscription(JointState, 'cable_length', lengths.append, 1000)
        probe.create_subscription(JointState, 'joint_states', joints.append, 1000)
        probe.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 100)
        answer = auto_init(ros, probe)
        assert answer.success, answer.message
        assert sim.sample.true_length < 30.0 - 0.5            # the CiA 402 drive moved it
        assert sim.drive.boots == 1
        # the stop after auto-init is a quick stop: the drive leaves Operation enabled
        assert spin_until(ros.executor, lambda: sim.drive.machine.state != cia402.ENABLED, 2.0)
        assert spin_until(ros.executor, lambda: abs(sim.sim.omega) < 1e-9, 5.0)
        count = len(lengths)
        assert spin_until(ros.executor, lambda: len(lengths) > count + 20)
        assert abs(lengths[-1].position[0] - sim.sample.true_length) < 0.02

        def healthy():
            found = [device_status(diagnostics, d) for d in ('encoder', 'drive', 'colour')]
            return all(f is not None and f[0] == DiagnosticStatus.OK for f in found)
        assert spin_until(ros.executor, healthy, 5.0)

        # the encoder reboots: it restarts counting from 0 (the drum has not moved)
        held = bridge.canopen.winches[0]
        before = len(joints)
        sim.encoder.reboot()
        assert spin_until(ros.executor, lambda: held.encoder.restarts == 1, 2.0)
        # the estimator was told (its reset service) before any joint_states came again
        assert spin_until(ros.executor, lambda: not held.hold and held.encoder.ready, 5.0)
        assert estimator.known_length() is None
        assert spin_until(ros.executor, lambda: len(joints) > before + 20)
        restarted = [m.position[0] for m in joints[before:]]
        assert abs(restarted[-1]) < 0.01                  # the new count, from its restart
        assert spin_until(ros.executor, lambda: device_status(diagnostics, 'encoder')[2][
            'restarts'] == '1', 2.0)                        # reported on /diagnostics
        # nothing published after the reboot is wrong: no length until identified again
        after = [m for m in lengths if stamp(m) > stamp(joints[before])]
        assert not after or all(abs(m.position[0] - sim.sample.true_length) < 0.03
                                for m in after)
        answer = auto_init(ros, probe)
        assert answer.success, answer.message
        assert spin_until(ros.executor, lambda: abs(sim.sim.omega) < 1e-9, 5.0)
        count = len(lengths)
        assert spin_until(ros.executor, lambda: len(lengths) > count + 20)
        assert abs(lengths[-1].position[0] - sim.sample.true_length) < 0.02

        # every exit path stops the drive: the operator drives it, then the bridge stops
        operator = probe.create_publisher(Float64, 'drum_velocity_command', 10)

        def driving():
            operator.publish(Float64(data=2.0))
            return sim.drive.machine.state == cia402.ENABLED and abs(sim.sim.omega) > 0.5
        assert spin_until(ros.executor, driving, 5.0)
        bridge.stop()                                       # what SIGTERM runs
        assert spin_until(ros.executor, lambda: sim.drive.machine.state != cia402.ENABLED, 2.0)
        assert spin_until(ros.executor, lambda: abs(sim.sim.omega) < 1e-9, 2.0)


def test_drive_fault_fails_auto_init_with_its_reason_and_only_a_reset_clears_it():
    with RosContext() as ros:
        sim, bridge, estimator = graph(ros)
        probe = ros.node('probe', namespace='/winch1')
        faults = []
        from rclpy.qos import DurabilityPolicy, QoSProfile
        probe.create_subscription(String, 'drive_fault', lambda m: faults.append(m.data),
                                  QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        client = probe.create_client(Trigger, 'winch_estimator/auto_init')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert spin_until(ros.executor, lambda: sim.drive.machine.state == cia402.ENABLED, 10.0)
        sim.drive.fault(0x2310)
        assert spin_until(ros.executor, future.done, 10.0)
        answer = future.result()
        assert not answer.success
        assert 'drive fault' in answer.message and '0x2310' in answer.message, answer.message
        assert faults and '0x2310' in faults[-1]
        # commands do not clear a fault, nor move the drum
        operator = probe.create_publisher(Float64, 'drum_velocity_command', 10)
        for _ in range(10):
            operator.publish(Float64(data=2.0))
            spin_until(ros.executor, lambda: False, 0.05)
        assert sim.drive.faulted and abs(sim.sim.omega) < 1e-9
        reset = probe.create_client(Trigger, 'drive_fault_reset')
        assert reset.wait_for_service(timeout_sec=5.0)
        done = reset.call_async(Trigger.Request())
        assert spin_until(ros.executor, done.done, 5.0) and done.result().success
        assert spin_until(ros.executor, lambda: faults[-1] == '', 5.0)
        assert not sim.drive.faulted
        assert spin_until(ros.executor, lambda: estimator.drive_fault == '', 5.0)
        answer = auto_init(ros, probe)
        assert answer.success, answer.message


def test_heartbeat_loss_goes_to_diagnostics_and_the_device_is_configured_again():
    with RosContext() as ros:
        sim, bridge, estimator = graph(ros)
        probe = ros.node('probe')
        diagnostics = []
        probe.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 100)
        assert spin_until(ros.executor, lambda: (device_status(diagnostics, 'drive') or [1])[0]
                          == DiagnosticStatus.OK, 5.0)
        sim.drive.stop_heartbeat()

        def reported():
            found = device_status(diagnostics, 'drive')
            return found is not None and found[0] == DiagnosticStatus.ERROR
        assert spin_until(ros.executor, reported, 5.0)
        # then configured again (which writes 0x1017: the heartbeat comes back)
        state = bridge.canopen.winches[0]
        assert spin_until(ros.executor, lambda: state.drive.restarts >= 1 and state.drive.ready,
                          5.0)
        assert spin_until(ros.executor, lambda: device_status(diagnostics, 'drive')[0]
                          == DiagnosticStatus.OK, 5.0)


def bridge_on(ros, channel, **parameters):
    from cable_vernier.can.bridge_node import CanBridgeNode
    values = {'interface': 'virtual', 'channel': channel, 'bitrate': 0,
              'winches': ['winch1'], 'winch_ids': [0], 'canopen_startup_timeout': 2.0,
              **parameters}
    return CanBridgeNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in values.items()])


def test_start_up_errors_name_the_values():
    from cable_vernier.can.canopen_devices import SimulatedCanopenDevices, SimulatedEncoder406
    channel = f'canopen-{uuid.uuid4().hex[:8]}'
    devices = SimulatedCanopenDevices(can.Bus(interface='virtual', channel=channel))
    try:
        devices.add(SimulatedEncoder406(devices.network, 0x40, 1024)).boot()
        with RosContext() as ros:
            with pytest.raises(ConfigError) as info:
                bridge_on(ros, channel, canopen_encoder_ids=[0x40])
            assert info.value.key == 'canopen_encoder_ids'
            assert '1024' in info.value.message and '4096' in info.value.message
            # node-ID 0x10 would answer on 0x710, the DBC's ColourHeartbeat of winch 0
            with pytest.raises(ConfigError) as info:
                bridge_on(ros, channel, canopen_encoder_ids=[0x10])
            assert '0x710' in info.value.message and 'ColourHeartbeat' in info.value.message
            with pytest.raises(ConfigError) as info:
                bridge_on(ros, channel, canopen_encoder_ids=[0x40, 0x41])
            assert info.value.key == 'canopen_encoder_ids'
            # a device that does not answer: the node starts and keeps trying
            bridge = bridge_on(ros, channel, canopen_drive_ids=[0x55],
                               canopen_startup_timeout=0.3)
            state = bridge.canopen.winches[0]
            assert not state.drive.ready
            # a command to it says why the drum cannot move (on drive_fault: auto-init fails)
            assert 'drive not configured' in bridge.canopen.command(0, 1.0)
            assert state.fault_text.startswith('drive not configured')
            bridge.destroy_node()
    finally:
        devices.close()


def test_lost_pdos_and_a_drive_reboot_while_moving():
    with RosContext() as ros:
        sim, bridge, estimator = graph(ros)
        probe = ros.node('probe', namespace='/winch1')
        joints, diagnostics = [], []
        probe.create_subscription(JointState, 'joint_states', joints.append, 1000)
        probe.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 100)
        operator = probe.create_publisher(Float64, 'drum_velocity_command', 10)

        def drive(seconds, condition=lambda: True):
            end = sim.sim.t + seconds

            def go():
                operator.publish(Float64(data=2.0))
                return sim.sim.t > end and condition()
            assert spin_until(ros.executor, go, 10.0 + seconds)
        drive(0.5, lambda: abs(sim.sim.omega) > 1.0)
        # PDOs lost for 0.3 s while the drum turns: counted, and the angle is still right
        sim.encoder.drop_pdos = True
        drive(0.3)
        sim.encoder.drop_pdos = False
        count = len(joints)
        drive(0.3, lambda: len(joints) > count + 10)
        state = bridge.canopen.winches[0]
        assert state.gaps.lost >= 1                 # (how many depends on the tick rate)
        assert spin_until(ros.executor, lambda: int(device_status(
            diagnostics, 'encoder')[2]['pdo_lost']) >= 1, 2.0)
        # at rest, the angle is the drum's: no unwrapping error across the gap
        operator.publish(Float64(data=0.0))
        assert spin_until(ros.executor, lambda: abs(sim.sim.omega) < 1e-9, 5.0)
        count = len(joints)
        assert spin_until(ros.executor, lambda: len(joints) > count + 10, 5.0)
        assert abs(joints[-1].position[0] - sim.sample.angle) < 0.005
        # the drive reboots while commanded: configured again, enabled by the next commands
        sim.drive.reboot()
        assert spin_until(ros.executor, lambda: state.drive.restarts == 1, 2.0)
        drive(0.5, lambda: sim.drive.machine.state == cia402.ENABLED and
              abs(sim.sim.omega) > 1.0)
        assert sim.drive.boots == 2 and state.drive.ready


def test_a_restart_whose_boot_up_was_lost_is_seen_in_the_heartbeat():
    with RosContext() as ros:
        sim, bridge, estimator = graph(ros)
        state = bridge.canopen.winches[0]
        assert spin_until(ros.executor, lambda: state.encoder.ready and not state.hold, 5.0)
        spin_until(ros.executor, lambda: False, 0.5)      # past the start-up grace
        sim.encoder.reboot(bootup_lost=True)
        sim.encoder.node.sdo[0x1017].raw = 100            # its own default heartbeat
        assert spin_until(ros.executor, lambda: state.encoder.restarts == 1, 3.0)
        assert spin_until(ros.executor, lambda: state.encoder.ready and not state.hold, 5.0)
        assert spin_until(ros.executor, lambda: sim.encoder.node.nmt.state == 'OPERATIONAL',
                          2.0)                            # started again (NMT is asynchronous)


def test_a_bring_up_file_with_canopen_devices():
    """mode simulated: the winches' simulators take can.protocol canopen, the bridge the
    node-IDs (0x40 / 0x50 + winch id, the simulators' defaults)."""
    from cable_vernier.app.bringup import create_nodes, parse_bringup
    spec = parse_bringup({
        'common': {'config_file': 'paper29'},
        'can': {'mode': 'simulated', 'bridge': {'canopen_encoder_ids': [0x40, 0x41],
                                                'canopen_drive_ids': [0x50, 0x51]}},
        'winches': [{'name': 'left', 'sim': {'can.protocol': 'canopen'}},
                    {'name': 'right', 'sim': {'can.protocol': 'canopen'}}]})
    with RosContext() as ros:
        nodes = create_nodes(spec, context=ros.context)
        for node in nodes:
            ros.executor.add_node(node)
        bridge = nodes[-1]
        assert [w.spec.encoder_id for w in bridge.canopen.winches.values()] == [0x40, 0x41]
        assert all(w.encoder.ready and w.drive.ready for w in bridge.canopen.winches.values())
        probe = ros.node('probe')
        joints = []
        probe.create_subscription(JointState, '/right/joint_states', joints.append, 100)
        assert spin_until(ros.executor, lambda: len(joints) > 10)

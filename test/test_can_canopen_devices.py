"""The simulated CANopen devices (canopen.LocalNode with the shipped EDS files) against the
bridge's CANopen master (canopen.RemoteNode), on python-can's virtual bus: NMT boot-up and
start, SDO reads, PDO mapping, heartbeats, EMCY, the CiA 402 state machine, a fault and its
reset, the resolution check. No ROS here."""
import configparser
import queue
import time
import uuid

import can
import canopen
import pytest

from cable_vernier.can.canopen_devices import (default_eds_path, SimulatedCanopenDevices,
                                               SimulatedDrive402, SimulatedEncoder406)
from cable_vernier.can.canopen_master import (CanopenMaster, CanopenWinch, Configured,
                                              Emergency, Heartbeat, PdoGaps, Position, Status)
from cable_vernier.can import cia402


class Master:
    """A CanopenMaster fed by a reader loop on its own virtual bus (as the bridge does)."""

    def __init__(self, channel, winches, heartbeat=0.05):
        self.events = queue.SimpleQueue()
        self.bus = can.Bus(interface='virtual', channel=channel)
        self.master = CanopenMaster(winches, self.events.put, heartbeat)
        self.master.attach(self.bus)
        self.notifier = can.Notifier(self.bus, [self.on_message], 0.05)

    def on_message(self, message):
        if self.master.handles(message.arbitration_id):
            self.master.notify(message.arbitration_id, message.data, message.timestamp)

    def wait(self, kind, condition=lambda e: True, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                event = self.events.get(timeout=0.05)
            except queue.Empty:
                continue
            if isinstance(event, kind) and condition(event):
                return event
        raise AssertionError(f'no {kind.__name__} event')

    def close(self):
        self.notifier.stop()
        self.master.close()
        self.bus.shutdown()


@pytest.fixture
def bus_pair():
    channel = f'canopen-{uuid.uuid4().hex[:8]}'
    devices = SimulatedCanopenDevices(can.Bus(interface='virtual', channel=channel))
    yield channel, devices
    devices.close()


def mandatory(path):
    eds = configparser.ConfigParser()
    eds.optionxform = str
    eds.read(path)
    listed = set()
    for section in ('MandatoryObjects', 'OptionalObjects'):
        listed |= {int(v, 16) for k, v in eds[section].items() if k != 'SupportedObjects'}
    return eds, listed


def test_shipped_eds_files_have_the_objects_of_their_profiles():
    for name, objects, device_type in [
            ('cia406_encoder.eds', {0x1000, 0x1017, 0x1018, 0x1800, 0x1A00, 0x6001, 0x6002,
                                    0x6004}, 406),
            ('cia402_drive.eds', {0x1000, 0x1017, 0x1018, 0x1400, 0x1600, 0x1800, 0x1A00,
                                  0x6040, 0x6041, 0x6060, 0x6061, 0x60FF, 0x606C}, 402)]:
        path = default_eds_path(name)
        eds, listed = mandatory(path)
        assert objects <= listed, sorted(hex(i) for i in objects - listed)
        for index in listed:            # every listed object has its section
            assert f'{index:X}' in eds, hex(index)
        od = canopen.import_od(path, 1)
        assert od[0x1000].default & 0xFFFF == device_type
        assert {0x1000, 0x1001, 0x1018} <= {int(v, 16) for k, v in eds['MandatoryObjects'].items()
                                            if k != 'SupportedObjects'}


def test_encoder_configured_over_sdo_sends_position_pdos_and_heartbeats(bus_pair):
    channel, devices = bus_pair
    encoder = devices.add(SimulatedEncoder406(devices.network, 0x41, 4096, counter_offset=7))
    master = Master(channel, [CanopenWinch(1, 'w', 4096, encoder_id=0x41,
                                           encoder_eds=default_eds_path('cia406_encoder.eds'))])
    try:
        encoder.boot()
        master.master.configure(1, 'encoder')
        done = master.wait(Configured)
        assert done.ok, done.detail
        assert done.total_range == 1 << 24                       # 0x6002 of the EDS
        assert encoder.node.sdo[0x1017].raw == 50                # heartbeat written
        beat = master.wait(Heartbeat, lambda e: e.state == 5)    # NMT start: operational
        assert beat.device == 'encoder' and encoder.node.nmt.state == 'OPERATIONAL'
        encoder.update(2.5 * 3.141592653589793)                  # 1.25 revolutions
        position = master.wait(Position)
        assert position.counts == 5120 + 7 and position.winch_id == 1
        encoder.update(-0.02)                  # -13 + 7 counts: below zero, wraps at 2^24
        assert master.wait(Position).counts == (1 << 24) - 6
        # a reboot: boot-up message (state 0), the configuration is gone (no heartbeat, no PDO)
        encoder.reboot()
        assert master.wait(Heartbeat, lambda e: e.state == 0).device == 'encoder'
        assert encoder.node.nmt.state == 'PRE-OPERATIONAL'
        assert encoder.node.sdo[0x1017].raw == 0
    finally:
        master.close()


def test_resolution_mismatch_is_a_permanent_error_naming_both(bus_pair):
    channel, devices = bus_pair
    encoder = devices.add(SimulatedEncoder406(devices.network, 0x42, 1024))
    master = Master(channel, [CanopenWinch(0, 'left', 4096, encoder_id=0x42,
                                           encoder_eds=default_eds_path('cia406_encoder.eds'))])
    try:
        encoder.boot()
        master.master.configure(0, 'encoder')
        done = master.wait(Configured)
        assert not done.ok and done.permanent
        assert '1024' in done.detail and '4096' in done.detail and '0x6001' in done.detail
        assert encoder.node.nmt.state == 'PRE-OPERATIONAL'       # never started
    finally:
        master.close()


def test_drive_state_machine_through_pdos_fault_and_reset(bus_pair):
    channel, devices = bus_pair
    drive = devices.add(SimulatedDrive402(devices.network, 0x51, command_timeout=10.0))
    master = Master(channel, [CanopenWinch(0, 'w', 4096, drive_id=0x51,
                                           drive_eds=default_eds_path('cia402_drive.eds'))])
    control = cia402.DriveControl()

    def step():   # one controlword for the last statusword, then the drive's answer
        cw, run = control.controlword()
        master.master.send_drive(0, cw, int(round(control.wanted * units)) if run else 0)
        return cw

    try:
        drive.boot()
        master.master.configure(0, 'drive')
        status = master.wait(Status)
        done = master.wait(Configured)
        assert done.ok, done.detail
        units = done.units_per_rad
        assert units == pytest.approx(10000 * 20 / (2 * 3.141592653589793))
        assert drive.mode == 3                                   # profile velocity
        control.statusword = status.statusword
        assert control.state == cia402.SWITCH_ON_DISABLED
        control.wanted = 2.0
        for expected in (cia402.READY, cia402.SWITCHED_ON, cia402.ENABLED):
            step()
            control.statusword = master.wait(
                Status, lambda e: cia402.state_of(e.statusword) == expected).statusword
        assert step() == cia402.CW_ENABLE
        deadline = time.monotonic() + 2.0
        while drive.command() == 0.0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert drive.command() == pytest.approx(2.0, abs=1e-4)  # rad/s from drive units
        # zero: quick stop, the drive leaves Operation enabled and the drum stops
        control.wanted = 0.0
        assert step() == cia402.CW_QUICK_STOP
        master.wait(Status, lambda e: cia402.state_of(e.statusword) == cia402.SWITCH_ON_DISABLED)
        assert drive.command() == 0.0
        # a fault: EMCY with its code, Fault state; commands do not move it, a reset does
        drive.fault(0x2310)
        emcy = master.wait(Emergency)
        assert emcy.code == 0x2310 and emcy.device == 'drive'
        control.statusword = master.wait(Status, lambda e: e.statusword & 0x8).statusword
        assert control.faulted
        control.wanted = 3.0
        assert step() == cia402.CW_DISABLE_VOLTAGE and drive.faulted
        control.fault_reset()
        assert step() == cia402.CW_FAULT_RESET
        control.statusword = master.wait(Status, lambda e: not e.statusword & 0x8).statusword
        assert control.state == cia402.SWITCH_ON_DISABLED and not drive.faulted
    finally:
        master.close()


def test_device_side_state_machine_follows_cia402():
    m = cia402.DriveStateMachine()
    assert m.state == cia402.SWITCH_ON_DISABLED
    assert m.command(cia402.CW_ENABLE) == cia402.SWITCH_ON_DISABLED   # no shortcut
    for cw, state in [(cia402.CW_SHUTDOWN, cia402.READY), (cia402.CW_SWITCH_ON,
                                                           cia402.SWITCHED_ON),
                      (cia402.CW_ENABLE, cia402.ENABLED), (cia402.CW_SWITCH_ON,
                                                           cia402.SWITCHED_ON),
                      (cia402.CW_ENABLE, cia402.ENABLED),
                      (cia402.CW_QUICK_STOP, cia402.SWITCH_ON_DISABLED)]:
        assert m.command(cw) == state
        assert cia402.state_of(m.statusword) == state
    m.fault(0x3210)
    assert m.command(cia402.CW_SHUTDOWN) == cia402.FAULT
    assert m.command(cia402.CW_FAULT_RESET) == cia402.SWITCH_ON_DISABLED and not m.error_code
    # the master never enables a drive in fault, whatever the wish
    control = cia402.DriveControl(statusword=cia402.statusword_of(cia402.FAULT), wanted=5.0)
    assert control.controlword() == (cia402.CW_DISABLE_VOLTAGE, False)


def test_pdo_gaps_count_lost_and_drop_older_frames():
    gaps = PdoGaps()
    for i in range(20):
        assert gaps.update(i * 0.01)
    assert gaps.update(0.19 + 0.04)            # three PDOs missing
    assert gaps.lost == 3
    assert not gaps.update(0.1)                 # older than the last one: dropped
    assert gaps.out_of_order == 1

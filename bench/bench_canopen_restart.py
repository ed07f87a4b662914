"""Benchmark: how soon can_bridge sees a CANopen encoder restart, in heartbeat periods.

The CANopen graph of test_can_canopen_bridge (a simulated CiA 406 encoder and CiA 402 drive,
canopen.LocalNode on python-can's virtual bus, can_bridge, winch_estimator; heartbeat period
0.1 s, heartbeat_tolerance 3), one rclpy executor. Three kinds of restart, REPEATS each:
a reboot with its boot-up frame, a reboot whose boot-up frame was lost (seen in the next
pre-operational heartbeat), and an encoder that goes silent (heartbeat loss, tolerance 3
periods). Detection = the bridge's restart counter for the encoder going up (it then
reconfigures the device and withholds joint_states until the estimator has reset). Target:
a reboot detected within 2 heartbeat periods. Prints one JSON object; run inside rosns.
"""
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test'))

from ros_helpers import RosContext, spin_until  # noqa: E402
from test_can_canopen_bridge import graph  # noqa: E402

PERIOD = 0.1
REPEATS = int(os.environ.get('BENCH_RESTART_REPEATS', '5'))


def detection(ros, sim, state, kind):
    assert spin_until(ros.executor, lambda: state.encoder.ready and not state.hold, 10.0)
    spin_until(ros.executor, lambda: False, 0.5)          # past the start-up grace
    before = state.encoder.restarts
    start = time.monotonic()
    if kind == 'reboot':
        sim.encoder.reboot()
    elif kind == 'reboot_bootup_lost':
        sim.encoder.reboot(bootup_lost=True)
        sim.encoder.node.sdo[0x1017].raw = int(PERIOD * 1000)
    else:
        sim.encoder.stop_heartbeat()
    seen = spin_until(ros.executor, lambda: state.encoder.restarts > before, 5.0)
    elapsed = time.monotonic() - start
    if kind == 'silent':
        sim.encoder.node.sdo[0x1017].raw = int(PERIOD * 1000)   # beats again
        sim.encoder.reboot()
    return elapsed / PERIOD if seen else None


def main():
    result = {'benchmark': 'canopen_restart', 'heartbeat_period_s': PERIOD,
              'heartbeat_tolerance': 3.0, 'repeats': REPEATS,
              'load_average_before': [round(v, 2) for v in os.getloadavg()], 'kinds': {}}
    for kind in ('reboot', 'reboot_bootup_lost', 'silent'):
        periods = []
        for _ in range(REPEATS):
            with RosContext() as ros:
                sim, bridge, _ = graph(ros)
                periods.append(detection(ros, sim, bridge.canopen.winches[0], kind))
        found = [p for p in periods if p is not None]
        result['kinds'][kind] = {
            'detected': f'{len(found)}/{len(periods)}',
            'periods': [None if p is None else round(p, 2) for p in periods],
            'median_periods': round(statistics.median(found), 2) if found else None,
            'max_periods': round(max(found), 2) if found else None}
        print(f'{kind}: {result["kinds"][kind]}', file=sys.stderr)
    reboots = [p for k in ('reboot', 'reboot_bootup_lost')
               for p in result['kinds'][k]['periods']]
    result['target'] = 'a reboot detected within 2 heartbeat periods'
    result['target_met'] = all(p is not None and p <= 2.0 for p in reboots)
    result['load_average_after'] = [round(v, 2) for v in os.getloadavg()]
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()

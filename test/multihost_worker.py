"""Winches on separate hosts: one scenario of test/test_multihost.py, run inside the outer
private namespace that ``multihost.run_confined`` makes. Prints one JSON object (the
measurements) as its last stdout line; the test asserts on it. Exit 77: cannot build here.

  sudo PYTHONPATH=$PWD .venv/bin/python test/multihost_worker.py subnet|static_peers|server

re-runs itself in ``unshare --net --mount --propagation private`` (``multihost.run_confined``,
which also sets the environment flag the topology checks) and prints the figures.
Hosts: a = winch_sim + winch_estimator of /winch1 and a local probe, b = the same for
/winch2, c = the operator's rclpy client (test/multihost_agent.py).
"""
from __future__ import annotations

import json
import os
import random
import select
import subprocess
import sys
import sysconfig
import tempfile
import time

from multihost import HERE, OUTER_ENV, run_confined, SKIP_EXIT, Topology, TopologyError, \
    unavailable

ROOT = os.path.dirname(HERE)
WINCHES = {'a': ('winch1', 25.0), 'b': ('winch2', 18.0)}
SERVER_PORT = 11811


class Agent:
    """An operator probe (test/multihost_agent.py) on one host, asked one line at a time."""

    def __init__(self, host, env, topics, services, log, best_effort=()):
        argv = [sys.executable, os.path.join(HERE, 'multihost_agent.py')]
        for topic in topics:
            argv += ['--topic', topic]
        for topic in best_effort:
            argv += ['--best-effort-topic', topic]
        for service in services:
            argv += ['--service', service]
        self.proc = host.popen(argv, env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=log, text=True)
        self.ready = self.read(60.0)['ready']

    def read(self, timeout):
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        if not ready:
            raise TopologyError(f'agent did not answer within {timeout} s')
        line = self.proc.stdout.readline()
        if not line:
            raise TopologyError('agent exited')
        reply = json.loads(line)
        if 'error' in reply:
            raise TopologyError(reply['error'])
        return reply

    def ask(self, op, timeout=None, **kwargs):
        cmd = {'op': op, **kwargs}
        if timeout is not None:
            cmd['timeout'] = timeout
        self.proc.stdin.write(json.dumps(cmd) + '\n')
        self.proc.stdin.flush()
        return self.read((timeout or 0) + 30.0)


def ros_env(topology, host, discovery, domain):
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(('ROS_', 'RMW_', 'FASTRTPS_', 'FASTDDS_'))}
    env['PYTHONPATH'] = os.pathsep.join([ROOT, HERE, env.get('PYTHONPATH', '')]).rstrip(':')
    env['ROS_DOMAIN_ID'] = str(domain)
    env['PYTHONUNBUFFERED'] = '1'
    if discovery == 'subnet':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    elif discovery == 'static_peers':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env['ROS_STATIC_PEERS'] = ';'.join(
            h.address for h in topology.hosts.values() if h is not host)
    elif discovery == 'server':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env['ROS_DISCOVERY_SERVER'] = f'{topology["c"].address}:{SERVER_PORT}'
    else:
        raise ValueError(discovery)
    return env


def start_winch(topology, name, env, logdir):
    host = topology[name]
    ns, length = WINCHES[name]
    common = ['--ros-args', '-r', f'__ns:=/{ns}', '-p', 'config_file:=paper29']
    with open(os.path.join(logdir, f'{ns}_sim.log'), 'w') as log:
        host.popen([sys.executable, '-m', 'cable_vernier.ros.sim_node', *common,
                    '-p', 'rate:=100.0', '-p', f'sim.initial_length:={length}',
                    '-p', f'cable_name:=cable_{ns}', '-p', 'sim.seed:=1'],
                   env, stdout=log, stderr=subprocess.STDOUT)
    with open(os.path.join(logdir, f'{ns}_estimator.log'), 'w') as log:
        host.popen([sys.executable, '-m', 'cable_vernier.ros.estimator_node', *common,
                    '-p', f'cable_name:=cable_{ns}', '-p', 'auto_init.velocity:=8.0',
                    '-p', 'auto_init.stall_timeout:=3.0', '-p', 'auto_init.match_timeout:=30.0'],
                   env, stdout=log, stderr=subprocess.STDOUT)


def window(arrivals, start, end):
    """Count and largest gap (s) of the arrivals in [start, end], the edges included."""
    inside = [t for t in arrivals if start <= t <= end]
    points = [start, *inside, end]
    return len(inside), max(b - a for a, b in zip(points, points[1:]))


def median(values):
    values = sorted(values)
    return values[len(values) // 2] if values else None


def quantile(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))] if values else None


def bring_up(topology, discovery, domain, logdir, result):
    start = time.monotonic()
    env = {name: ros_env(topology, topology[name], discovery, domain)
           for name in topology.hosts}
    if discovery == 'server':
        # The wheel's binary finds its libraries only with LD_LIBRARY_PATH (venv/lib and
        # the wheel's own .libs directory).
        server = os.path.join(os.path.dirname(sys.executable), 'fast-discovery-server')
        libs = [os.path.join(sys.prefix, 'lib'),
                os.path.join(sysconfig.get_paths()['purelib'], 'ros_fastrtps.libs')]
        server_env = dict(env['c'], LD_LIBRARY_PATH=os.pathsep.join(libs))
        with open(os.path.join(logdir, 'discovery_server.log'), 'w') as log:
            result['server'] = topology['c'].popen(
                [server, '-i', '0', '-l', topology['c'].address, '-p', str(SERVER_PORT)],
                server_env, stdout=log, stderr=subprocess.STDOUT)
    for name in WINCHES:
        start_winch(topology, name, env[name], logdir)
    topics = [f'/{ns}/cable_length' for ns, _ in WINCHES.values()]
    services = [f'/{ns}/winch_estimator/auto_init' for ns, _ in WINCHES.values()]
    logs = {name: open(os.path.join(logdir, f'agent_{name}.log'), 'w') for name in 'ac'}
    local = Agent(topology['a'], env['a'], topics[:1], [], logs['a'])
    operator = Agent(topology['c'], env['c'], topics, services, logs['c'],
                     best_effort=topics if discovery == 'static_peers' else ())
    result['timeline']['agents'] = round(time.monotonic() - start, 1)
    found = operator.ask('wait_services', timeout=60.0)
    result['discovery'] = {'ok': found['ok'], 'services_after': round(found['elapsed'], 3)}
    if not found['ok']:
        raise TopologyError('the operator did not discover both auto_init services')
    answers = operator.ask('call', services=services, timeout=90.0)['answers']
    result['auto_init'] = answers
    for topic in topics:
        ok = operator.ask('wait_lengths', topic=topic, after=0.0, count=50, timeout=30.0)['ok']
        result.setdefault('lengths_at_operator', {})[topic] = ok
    return local, operator, topics, services


def steady(operator, topic):
    """Wait until the lengths flow with a small latency (after the previous phase)."""
    now = operator.ask('now')['now']
    if not operator.ask('wait_lengths', topic=topic, after=now, count=100, timeout=30.0,
                        max_latency=0.1)['ok']:
        raise TopologyError(f'{topic}: no steady flow of lengths at the operator')


def link_down_phase(topology, local, operator, topics, services, result):
    """Host a's bridge port down for 2 s."""
    a = topology['a']
    steady(operator, topics[0])
    t_down = operator.ask('now')['now']
    a.link_down()
    call = operator.ask('call', services=services[:1], timeout=1.0)['answers'][services[0]]
    # The fault lasts 2 s (the fault's definition, not a wait for a result).
    time.sleep(max(0.0, t_down + 2.0 - time.monotonic()))
    a.link_up()
    t_up = time.monotonic()
    back = operator.ask('wait_lengths', topic=topics[0], after=t_up, count=20, timeout=30.0)
    t_end = operator.ask('now')['now']
    after = operator.ask('call', services=services[:1], timeout=30.0)['answers'][services[0]]
    at_c = operator.ask('lengths', topic=topics[0])['arrivals']
    other_at_c = operator.ask('lengths', topic=topics[1])['arrivals']
    at_a = local.ask('lengths', topic=topics[0])['arrivals']
    local_count, local_gap = window(at_a, t_down, t_up)
    other_count, other_gap = window(other_at_c, t_down, t_up)
    _, gap = window(at_c, t_down - 0.5, t_end)
    result['link_down'] = {
        'down_for': round(t_up - t_down, 3),
        'call_during': call,
        'recovered': back['ok'],
        'recovery_after_up': None if back['first'] is None else round(back['first'] - t_up, 3),
        'gap_at_operator': round(gap, 3),
        'local_lengths_during': local_count, 'local_max_gap': round(local_gap, 3),
        'other_winch_lengths_during': other_count, 'other_winch_max_gap': round(other_gap, 3),
        'call_after': after,
    }


def rate_phase(topology, local, operator, topics, services, result, rate='64kbit',
               hold=5.0):
    """Host a's link limited by tbf for `hold` s, then released."""
    a = topology['a']
    steady(operator, topics[0])
    b0, t_b0 = a.bytes_from(), time.monotonic()
    operator.ask('wait_lengths', topic=topics[0], after=t_b0, count=200, timeout=30.0)
    t0 = operator.ask('now')['now']
    b1 = a.bytes_from()
    a.rate_limit(rate)
    call = operator.ask('call', services=services[:1], timeout=hold)['answers'][services[0]]
    time.sleep(max(0.0, t0 + hold - time.monotonic()))
    dropped = a.dropped()
    b2 = a.bytes_from()
    a.clear_shaping()
    t1 = time.monotonic()
    # Lengths queued when the limit goes are delivered late: recovered is when they come
    # with a latency under 0.1 s again.
    back = operator.ask('wait_lengths', topic=topics[0], after=t1, count=50, timeout=30.0,
                        max_latency=0.1)
    at = operator.ask('lengths', topic=topics[0])
    pairs = list(zip(at['arrivals'], at['latencies']))
    limited = [lat for t, lat in pairs if t0 + 1.0 <= t <= t1]
    count, gap = window([t for t, _ in pairs], t0, t1)
    local_count, local_gap = window(local.ask('lengths', topic=topics[0])['arrivals'], t0, t1)
    before = [t for t, _ in pairs if t_b0 <= t < t0]
    result['rate_limit'] = {
        'rate': rate, 'for': round(t1 - t0, 3),
        'lengths_per_s_before': round(len(before) / (t0 - t_b0), 1),
        'bytes_per_s_from_a_before': round((b1 - b0) / (t0 - t_b0)),
        'bytes_per_s_from_a_limited': round((b2 - b1) / (t1 - t0)),
        'lengths_per_s_limited': round(count / (t1 - t0), 1),
        'latency_limited_median': median(limited), 'latency_limited_max': max(limited or [0]),
        'max_gap_limited': round(gap, 3), 'qdisc_drops': dropped,
        'call_during': call,
        'local_lengths_per_s': round(local_count / (t1 - t0), 1),
        'local_max_gap': round(local_gap, 3),
        'recovered': back['ok'],
        'latency_settled_after': None if back['first'] is None else round(back['first'] - t1, 3),
    }


def lossy_phase(topology, local, operator, topics, services, result, hold=6.0):
    """Host c's link: 5 % loss each way (kernel), 20 ms delay each way (the relay)."""
    c = topology['c']
    steady(operator, topics[0])
    c.loss(0.05)
    c.set_delay(0.020)
    t0 = operator.ask('now')['now']
    calls = [operator.ask('call', services=services, timeout=10.0)['answers']
             for _ in range(3)]
    time.sleep(max(0.0, t0 + hold - time.monotonic()))
    t1 = time.monotonic()
    dropped = c.dropped()
    c.clear_shaping()
    c.set_delay(0.0)
    out = {'loss_each_way': 0.05, 'delay_each_way': 0.020, 'for': round(t1 - t0, 3),
           'qdisc_drops': dropped, 'calls': calls}
    for topic in [*topics, *(f'{t} best effort' for t in topics)]:
        at = operator.ask('lengths', topic=topic)
        pairs = [(t, lat) for t, lat in zip(at['arrivals'], at['latencies'])
                 if t0 + 1.0 <= t <= t1]
        base = [lat for t, lat in zip(at['arrivals'], at['latencies']) if t0 - 5.0 <= t < t0]
        count, gap = window([t for t, _ in pairs], t0 + 1.0, t1)
        out[topic] = {
            'lengths_per_s': round(count / (t1 - t0 - 1.0), 1),
            'latency_median': median([lat for _, lat in pairs]),
            'latency_p95': quantile([lat for _, lat in pairs], 0.95),
            'latency_median_before': median(base),
            'max_gap': round(gap, 3)}
    local_count, local_gap = window(local.ask('lengths', topic=topics[0])['arrivals'], t0, t1)
    out['local_lengths_per_s'] = round(local_count / (t1 - t0), 1)
    result['lossy'] = out


SCENARIOS = {
    'subnet': ('subnet', (), (link_down_phase, rate_phase)),
    'static_peers': ('static_peers', ('c',), (lossy_phase,)),
    'server': ('server', (), ()),
}


def main(argv):
    scenario = argv[0]
    discovery, relay, phases = SCENARIOS[scenario]
    domain = int(argv[1]) if len(argv) > 1 else random.randint(1, 100)
    result = {'scenario': scenario, 'discovery': None, 'domain': domain, 'timeline': {}}
    logdir_handle = tempfile.TemporaryDirectory(prefix=f'multihost-{scenario}-')
    logdir = logdir_handle.name
    start = time.monotonic()
    try:
        with Topology(['a', 'b', 'c'], relay=relay) as topology:
            result['addresses'] = {n: h.address for n, h in topology.hosts.items()}
            local, operator, topics, services = bring_up(topology, discovery, domain, logdir,
                                                         result)
            result['timeline']['up'] = round(time.monotonic() - start, 1)
            for phase in phases:
                phase(topology, local, operator, topics, services, result)
                result['timeline'][phase.__name__] = round(time.monotonic() - start, 1)
            if 'server' in result:
                # Discovery across hosts went through it (the range is LOCALHOST, no peers).
                result['server_alive'] = result.pop('server').poll() is None
    except TopologyError as exc:
        result['error'] = str(exc)
    result.pop('server', None)
    result['timeline']['down'] = round(time.monotonic() - start, 1)
    if 'error' in result:
        result['logs'] = {}
        for name in sorted(os.listdir(logdir)):
            with open(os.path.join(logdir, name)) as log:
                result['logs'][name] = log.read()[-1500:]
    logdir_handle.cleanup()
    print(json.dumps(result))
    return 0


def run_scenario(scenario, timeout=150.0):
    """Run one scenario in a fresh outer private namespace; its JSON result, or a string
    saying why a topology cannot be built here."""
    reason = unavailable()
    if reason:
        return reason
    proc = run_confined([sys.executable, os.path.abspath(__file__), scenario], timeout)
    if proc.returncode == SKIP_EXIT:
        return proc.stderr.strip()
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f'worker exit {proc.returncode}: {proc.stderr[-3000:]}')
    return json.loads(lines[-1])


if __name__ == '__main__':
    if os.environ.get(OUTER_ENV) != '1':
        # From a shell: re-run inside an outer private namespace and print the figures.
        outcome = run_scenario(sys.argv[1] if len(sys.argv) > 1 else 'subnet')
        print(outcome if isinstance(outcome, str) else json.dumps(outcome, indent=1))
        sys.exit(0 if isinstance(outcome, dict) and 'error' not in outcome else 1)
    sys.exit(main(sys.argv[1:]))

"""Soak (a benchmark, not CI): 8 winches live for --seconds, and the replay of an 8-winch,
--bag-hours simulated bag, with the memory of every process sampled.

Live: two bring-up processes (``cable-vernier bringup``, four winches each: a winch_estimator
and a winch_sim per winch, the demo's simulated winches: layered drum, 2 mm jitter, 2 %
missed marks, +-0.03 % strain), initialized with ``cable-vernier auto-init --all``, then the
drums driven on slow sinusoids (2 rad/s, period 40 s, about +-1.3 m of cable) by this
process, which also listens to every cable_length and true_cable_length (the simulator's
truth, same stamps) and /diagnostics. Every --sample s: RSS (psutil when installed, else
/proc/PID/status VmRSS) and CPU time of each process. A published length is WRONG when it
is more than --bound m (default 0.05) from the truth at its stamp (the demo's errors are
about 13 mm at most; a wrong identification is off by whole marks, metres). Lengths
published per winch come from the estimators' own counter (/diagnostics
``lengths_published``); received, compared and lag (receive wall time - stamp) from here.

Replay: an 8-winch bag of --bag-hours at --rate Hz (joint_states, color_readings and
true_cable_length per winch, the same simulated winches coiling 6 m then on sinusoids),
written with the project's BagWriter into a temporary directory (removed at the end), then
replayed by ``cable-vernier replay BAG --json`` in a subprocess whose RSS is sampled every
0.5 s. Prints one JSON object.

    nice -n 10 .venv/bin/python bench/bench_soak.py --seconds 600
"""
import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import cable_vernier.ros  # noqa: E402,F401 - confines discovery before rclpy loads

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WINCHES = 8
PER_PROCESS = 4
CONFIG = 'paper29'
VELOCITY = 2.0          # rad/s, amplitude of the drum sinusoid while tracking
PERIOD = 40.0           # s
RADIUS_ERROR = [0.004, -0.003, 0.002, -0.005]
try:
    import psutil
except ImportError:     # not in the venv: /proc
    psutil = None


def rss_mb(pid):
    if psutil is not None:
        try:
            return psutil.Process(pid).memory_info().rss / 2**20
        except psutil.Error:
            return None
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def cpu_s(pid):
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return None


def load():
    return [round(x, 2) for x in os.getloadavg()]


def winch_params(i):
    """Estimator and simulator parameters of winch i (0-based): the demo's winches."""
    name = f'w{i + 1}'
    est = {'cable_name': f'cable{i + 1}', 'auto_init.velocity': 4.0,
           'auto_init.timeout': 120.0, 'auto_init.max_travel': 30.0,
           'estimator.coiled_at_zero': 62.0, 'estimator.path_length': 16.0}
    sim = {'cable_name': f'cable{i + 1}', 'sim.initial_length': 16.0 + 0.9 * i,
           'sim.seed': i + 1, 'sim.drum.radius_error': RADIUS_ERROR[i % 4],
           'sim.sensors.miss': 0.02, 'sim.sensors.jitter': 0.002,
           'sim.strain.amplitude': 0.0003, 'sim.strain.period': 30.0}
    return name, est, sim


def write_bringups(tmp, rate):
    import yaml
    files = []
    for p in range(WINCHES // PER_PROCESS):
        winches = []
        for i in range(p * PER_PROCESS, (p + 1) * PER_PROCESS):
            name, est, sim = winch_params(i)
            winches.append({'name': name, 'estimator': est, 'sim': {**sim, 'rate': rate}})
        path = os.path.join(tmp, f'soak{p + 1}.yaml')
        with open(path, 'w', encoding='utf-8') as f:
            yaml.safe_dump({'common': {'config_file': CONFIG}, 'winches': winches}, f)
        files.append(path)
    return files


LAG_BINS = 60_000      # 1 ms bins: a fixed histogram, so the monitor's memory stays flat


def lag_bins():
    return np.zeros(LAG_BINS, np.int64)


def lag_percentile(bins, q):
    """The q-th percentile of the lags in ms (bin upper edge), None when empty."""
    total = int(bins.sum())
    if not total:
        return None
    return int(np.searchsorted(np.cumsum(bins), math.ceil(total * q / 100))) + 1


class Sampler:
    """RSS and CPU time of named processes, every `period` s."""

    def __init__(self, pids, period):
        self.pids = pids
        self.period = period
        self.series = {name: [] for name in pids}
        self.next = 0.0

    def tick(self, now, force=False):
        if now < self.next and not force:
            return
        self.next = now + self.period
        for name, pid in self.pids.items():
            rss = rss_mb(pid)
            if rss is not None:
                self.series[name].append((now, rss, cpu_s(pid)))

    def summary(self, since=None):
        out = {}
        for name, rows in self.series.items():
            rows = [r for r in rows if since is None or r[0] >= since]
            if not rows:
                continue
            t0, rss0, cpu0 = rows[0]
            t1, rss1, cpu1 = rows[-1]
            cpu = None if cpu0 is None or cpu1 is None or t1 <= t0 else \
                round(100 * (cpu1 - cpu0) / (t1 - t0), 1)
            out[name] = {'pid': self.pids[name], 'rss_start_mb': round(rss0, 1),
                         'rss_end_mb': round(rss1, 1),
                         'rss_max_mb': round(max(r[1] for r in rows), 1),
                         'rss_change_percent': round(100 * (rss1 - rss0) / rss0, 2),
                         'cpu_percent': cpu, 'samples': len(rows)}
        return out


def live(args, tmp):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    env = {**os.environ, 'PYTHONPATH': ROOT + os.pathsep + os.environ.get('PYTHONPATH', '')}
    program = [sys.executable, '-m', 'cable_vernier.cli']
    procs = {}
    for n, path in enumerate(write_bringups(tmp, args.rate), 1):
        log = open(os.path.join(tmp, f'bringup{n}.log'), 'w', encoding='utf-8')
        procs[f'bringup{n}'] = subprocess.Popen(
            [*program, 'bringup', path, '--ros-args', '--log-level', 'warn'],
            stdout=log, stderr=subprocess.STDOUT, env=env)
    names = [winch_params(i)[0] for i in range(WINCHES)]
    ns_of = {f'/{n}/winch_estimator': n for n in names}
    state = {n: {'received': 0, 'compared': 0, 'wrong': 0, 'unmatched': 0, 'max_error': 0.0,
                 'sq': 0.0, 'lags': lag_bins(), 'truth': {}, 'truth_count': 0, 'pending': [],
                 'diag': {}} for n in names}

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('soak_monitor', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    commands = {}

    def stamp_ns(msg):
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    for n in names:
        s = state[n]
        node.create_subscription(
            JointState, f'/{n}/cable_length',
            lambda m, s=s: s['pending'].append((stamp_ns(m), m.position[0], time.time())), 1000)

        def on_truth(m, s=s):
            s['truth'][stamp_ns(m)] = m.position[0]
            s['truth_count'] += 1
        node.create_subscription(JointState, f'/{n}/true_cable_length', on_truth, 1000)
        commands[n] = node.create_publisher(Float64, f'/{n}/drum_velocity_command', 10)

    def on_diagnostics(msg):
        for status in msg.status:
            n = ns_of.get(status.name.split(': ', 1)[0])
            if n is not None:
                state[n]['diag'] = {kv.key: kv.value for kv in status.values}
                state[n]['diag']['message'] = status.message
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 100)

    def match(final=False):
        """Compare the lengths older than 2 s with the truth; forget truth older than 10 s."""
        limit = time.time() * 1e9 - (0 if final else 2e9)
        for s in state.values():
            keep = []
            for ns, value, received in s['pending']:
                if ns > limit:
                    keep.append((ns, value, received))
                    continue
                s['received'] += 1
                lag_ms = int((received - ns * 1e-9) * 1000)
                s['lags'][min(max(lag_ms, 0), LAG_BINS - 1)] += 1
                truth = s['truth'].get(ns)
                if truth is None:
                    s['unmatched'] += 1
                    continue
                error = abs(value - truth)
                s['compared'] += 1
                s['sq'] += error * error
                s['max_error'] = max(s['max_error'], error)
                if error > args.bound:
                    s['wrong'] += 1
            s['pending'] = keep
            old = limit - 10e9
            for ns in [k for k in s['truth'] if k < old]:
                del s['truth'][ns]

    sampler = Sampler({'monitor': os.getpid(), **{k: p.pid for k, p in procs.items()}},
                      args.sample)
    result = {'rate_hz': args.rate, 'winches': WINCHES, 'processes_layout':
              f'{WINCHES // PER_PROCESS} bring-up processes of {PER_PROCESS} winches '
              '(estimator + simulator each), this monitor, the auto-init command'}
    try:
        # 1. every estimator reports
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not all(state[n]['diag'] for n in names):
            executor.spin_once(timeout_sec=0.05)
            sampler.tick(time.monotonic())
        missing = [n for n in names if not state[n]['diag']]
        if missing:
            raise RuntimeError(f'no diagnostics from {missing}')
        # 2. auto-init of all of them, through the command an operator uses
        started = time.monotonic()
        init = subprocess.Popen([*program, 'auto-init', '--all', '--timeout', '180',
                                 '--progress', '10'], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env)
        sampler.pids['auto_init_command'] = init.pid
        sampler.series['auto_init_command'] = []
        while init.poll() is None:
            executor.spin_once(timeout_sec=0.05)
            sampler.tick(time.monotonic())
            match()
        out, err = init.communicate()
        init_rss = sampler.summary().get('auto_init_command')
        sampler.pids.pop('auto_init_command')
        sampler.series.pop('auto_init_command')
        result['auto_init'] = {'exit_code': init.returncode,
                               'wall_s': round(time.monotonic() - started, 1),
                               'answers': out.strip().splitlines(), 'rss': init_rss}
        if init.returncode != 0:
            result['auto_init']['stderr_tail'] = err.strip().splitlines()[-5:]
        # 3. tracking for args.seconds, drums on sinusoids
        for s in state.values():      # count from here on
            s.update(received=0, compared=0, wrong=0, unmatched=0, max_error=0.0, sq=0.0,
                     lags=lag_bins(), truth_count=0)
        published0 = {n: int(state[n]['diag'].get('lengths_published', 0)) for n in names}
        result['load_at_tracking_start'] = load()
        t0 = time.monotonic()
        wall0 = time.time()
        sampler.tick(t0, force=True)
        next_command = next_match = t0
        while time.monotonic() - t0 < args.seconds:
            now = time.monotonic()
            if now >= next_command:
                next_command = now + 0.05
                for i, n in enumerate(names):
                    v = VELOCITY * math.sin(2 * math.pi * (now - t0) / PERIOD + i * 0.7)
                    commands[n].publish(Float64(data=v))
            executor.spin_once(timeout_sec=0.01)
            sampler.tick(now)
            if now >= next_match:
                next_match = now + 1.0
                match()
        for n in names:
            commands[n].publish(Float64(data=0.0))
        end = time.monotonic()
        sampler.tick(end, force=True)
        # the last diagnostics (period 1 s) and lengths
        wait = time.monotonic() + 2.5
        while time.monotonic() < wait:
            executor.spin_once(timeout_sec=0.05)
        match(final=True)
        elapsed = time.time() - wall0
        result['load_at_tracking_end'] = load()
        result['tracking_s'] = round(end - t0, 1)
        per = {}
        for n in names:
            s = state[n]
            d = s['diag']
            lags = s['lags']
            per[n] = {
                'lengths_published': int(d.get('lengths_published', 0)) - published0[n],
                'lengths_received': s['received'], 'compared': s['compared'],
                'unmatched_truth': s['unmatched'], 'wrong': s['wrong'],
                'max_error_mm': round(s['max_error'] * 1000, 2),
                'rms_error_mm': round(math.sqrt(s['sq'] / s['compared']) * 1000, 2)
                if s['compared'] else None,
                'truth_rate_hz': round(s['truth_count'] / elapsed, 1),
                'lag_p50_ms': lag_percentile(lags, 50), 'lag_p99_ms': lag_percentile(lags, 99),
                'lag_max_ms': lag_percentile(lags, 100),
                'stamp_far': d.get('stamp_far'), 'stamp_late': d.get('stamp_late'),
                'state': d.get('state'), 'level_message': d.get('message')}
        result['per_winch'] = per
        result['wrong_total'] = sum(p['wrong'] for p in per.values())
        result['lengths_published_total'] = sum(p['lengths_published'] for p in per.values())
        result['expected_samples_per_winch'] = round(args.rate * (end - t0))
        result['processes'] = sampler.summary(since=t0)
        result['processes_after_60s'] = sampler.summary(since=t0 + 60) \
            if args.seconds > 120 else None
        result['rss_series_mb'] = {k: [round(r[1], 1) for r in v if r[0] >= t0]
                                   for k, v in sampler.series.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return result


def build_bag(path, hours, rate):
    """8 winches: joint_states, color_readings, true_cable_length at `rate` Hz; the drum
    coils 6 m at 4 rad/s, then follows a sinusoid (2 rad/s, period 40 s)."""
    from cable_vernier.bag.fast_cdr import encode_joint_state
    from cable_vernier.bag.io import BagWriter, message_class, jazzy_typestore
    from cable_vernier.config_file import load_config
    from cable_vernier.core.simulator import SimScenario, WinchSimulator

    config = load_config(CONFIG)
    store = jazzy_typestore()
    Image, Header, Time = (message_class('sensor_msgs/msg/Image'),
                           message_class('std_msgs/msg/Header'),
                           message_class('builtin_interfaces/msg/Time'))
    sims = []
    for i in range(WINCHES):
        _, _, sim = winch_params(i)
        scenario = SimScenario.from_mapping({
            'initial_length': sim['sim.initial_length'] + 6.0,
            'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0,
                     'radius_error': RADIUS_ERROR[i % 4]},
            'sensors': {'miss': 0.02, 'jitter': 0.002},
            'strain': {'amplitude': 0.0003, 'period': 30.0}}, config)
        sims.append(WinchSimulator(config, scenario, seed=i + 1))
    sensors = config.mast.sensors
    # Templates: the bytes of one message; the stamp (bytes 4..12) and the values change.
    js_template = np.frombuffer(encode_joint_state(0, 0, '', ['drum'], (0.0,), (0.0,), (0.0,)),
                                np.uint8)
    probe = encode_joint_state(0, 0, '', ['drum'], (1.5,), (0.0,), (0.0,))
    js_pos = bytes(probe).index(np.float64(1.5).tobytes())
    truth_template = {i: np.frombuffer(encode_joint_state(
        0, 0, '', [f'cable{i + 1}'], (0.0,), (0.0,), (0.0,)), np.uint8) for i in range(WINCHES)}
    truth_pos = {i: bytes(encode_joint_state(0, 0, '', [f'cable{i + 1}'], (1.5,), (0.0,),
                                             (0.0,))).index(np.float64(1.5).tobytes())
                 for i in range(WINCHES)}
    image = Image(header=Header(stamp=Time(sec=0, nanosec=0), frame_id='mast'), height=sensors,
                  width=1, encoding='rgb8', is_bigendian=0, step=3,
                  data=np.zeros(3 * sensors, np.uint8))
    im_template = np.frombuffer(bytes(store.serialize_cdr(image, 'sensor_msgs/msg/Image')),
                                np.uint8)
    im_data = len(im_template) - 3 * sensors
    dt = 1.0 / rate
    total = int(round(hours * 3600 * rate))
    block = int(rate * 10)
    t_start = 1000.0
    coil_until = [None] * WINCHES
    last_true = [None] * WINCHES
    with BagWriter(path, 'mcap') as bag:
        for i in range(WINCHES):
            ns = f'/w{i + 1}'
            bag.add_topic(f'{ns}/joint_states', 'sensor_msgs/msg/JointState')
            bag.add_topic(f'{ns}/color_readings', 'sensor_msgs/msg/Image')
            bag.add_topic(f'{ns}/true_cable_length', 'sensor_msgs/msg/JointState')
        for first in range(0, total, block):
            n = min(block, total - first)
            records = []
            for i, sim in enumerate(sims):
                ns = f'/w{i + 1}'
                angle = np.empty(n)
                truth = np.empty(n)
                rgb = np.empty((n, 3 * sensors), np.uint8)
                stamps = np.empty(n, np.int64)
                for k in range(n):
                    t = (first + k) * dt
                    if coil_until[i] is None:
                        v = -4.0
                        if last_true[i] is not None and \
                                last_true[i] < winch_params(i)[2]['sim.initial_length']:
                            coil_until[i] = t
                    else:
                        v = VELOCITY * math.sin(2 * math.pi * (t - coil_until[i]) / PERIOD)
                    s = sim.step(dt, v)
                    last_true[i] = s.true_length
                    angle[k] = s.angle
                    truth[k] = s.true_length
                    rgb[k] = s.rgb.reshape(-1)
                    stamps[k] = int(round((t_start + s.stamp) * 1e9))
                sec, nsec = stamps // 1_000_000_000, stamps % 1_000_000_000
                stamp_bytes = np.empty((n, 8), np.uint8)
                stamp_bytes[:, :4] = sec.astype('<i4').view(np.uint8).reshape(n, 4)
                stamp_bytes[:, 4:] = nsec.astype('<u4').view(np.uint8).reshape(n, 4)
                js = np.tile(js_template, (n, 1))
                js[:, 4:12] = stamp_bytes
                js[:, js_pos:js_pos + 8] = angle.astype('<f8').view(np.uint8).reshape(n, 8)
                im = np.tile(im_template, (n, 1))
                im[:, 4:12] = stamp_bytes
                im[:, im_data:] = rgb
                tr = np.tile(truth_template[i], (n, 1))
                tr[:, 4:12] = stamp_bytes
                p = truth_pos[i]
                tr[:, p:p + 8] = truth.astype('<f8').view(np.uint8).reshape(n, 8)
                received = stamps + 200_000 + 1000 * i
                for topic, rows, offset in ((f'{ns}/joint_states', js, 0),
                                            (f'{ns}/color_readings', im, 50_000),
                                            (f'{ns}/true_cable_length', tr, 100)):
                    records.extend(zip((received + offset).tolist(), [topic] * n,
                                       [r.tobytes() for r in rows]))
            records.sort(key=lambda r: r[0])
            for timestamp, topic, data in records:
                bag.write_raw(topic, timestamp, data)
    return total


def replay(args, tmp):
    path = os.path.join(tmp, 'soak_bag')
    started = time.monotonic()
    samples = build_bag(path, args.bag_hours, args.rate)
    build_s = time.monotonic() - started
    size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(path) for f in fs)
    env = {**os.environ, 'PYTHONPATH': ROOT + os.pathsep + os.environ.get('PYTHONPATH', '')}
    load_before = load()
    started = time.monotonic()
    out_path = os.path.join(tmp, 'replay.json')
    with open(out_path, 'w', encoding='utf-8') as out:
        proc = subprocess.Popen([sys.executable, '-m', 'cable_vernier.cli', 'replay', path,
                                 '--config', CONFIG, '--json'], stdout=out,
                                stderr=subprocess.PIPE, text=True, env=env)
        series = []
        while proc.poll() is None:
            rss = rss_mb(proc.pid)
            if rss is not None:
                series.append((time.monotonic() - started, rss))
            time.sleep(0.5)
        err = proc.stderr.read()
    wall = time.monotonic() - started
    result = {'bag_hours': args.bag_hours, 'rate_hz': args.rate,
              'samples_per_winch': samples, 'messages': samples * WINCHES * 3,
              'bag_mb': round(size / 2**20, 1), 'build_s': round(build_s, 1),
              'replay_wall_s': round(wall, 1),
              'x_real_time': round(args.bag_hours * 3600 / wall, 1),
              'exit_code': proc.returncode, 'load_before': load_before, 'load_after': load()}
    if proc.returncode != 0:
        result['stderr_tail'] = err.strip().splitlines()[-5:]
        return result
    with open(out_path, encoding='utf-8') as f:
        report = json.load(f)
    if series:
        rss = [r for _, r in series]
        tenth = max(1, len(rss) // 10)
        result['rss_mb'] = {
            'at_10_percent': round(rss[tenth], 1), 'at_50_percent': round(rss[len(rss) // 2], 1),
            'at_90_percent': round(rss[-tenth], 1), 'max': round(max(rss), 1),
            'last': round(rss[-1], 1), 'samples': len(rss),
            'series': [round(r, 1) for r in rss[::max(1, len(rss) // 40)]]}
    keys = ('namespace', 'samples', 'compared', 'rms', 'p99', 'max', 'truth_window_missed',
            'initialized_at', 'final_state')
    result['per_winch'] = [{k: w.get(k) for k in keys} for w in report['winches']]
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=600.0,
                        help='tracking time of the live soak (default 600)')
    parser.add_argument('--rate', type=float, default=100.0,
                        help='simulated sensor rate, live and in the bag (default 100 Hz)')
    parser.add_argument('--bound', type=float, default=0.05,
                        help='a length further than this from the truth is wrong (m)')
    parser.add_argument('--sample', type=float, default=10.0,
                        help='seconds between memory samples of the live processes')
    parser.add_argument('--bag-hours', type=float, default=1.0,
                        help='simulated hours of the replayed bag (default 1)')
    parser.add_argument('--skip-live', action='store_true')
    parser.add_argument('--skip-replay', action='store_true')
    args = parser.parse_args(argv)
    result = {'load_start': load(), 'cpus': os.cpu_count(),
              'rss_source': 'psutil' if psutil else '/proc/PID/status VmRSS',
              'wrong_bound_m': args.bound}
    tmp = tempfile.mkdtemp(prefix='cable_vernier_soak_')
    try:
        if not args.skip_live:
            result['live'] = live(args, tmp)
        if not args.skip_replay:
            result['replay'] = replay(args, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    result['load_end'] = load()
    print(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Several "hosts" on one machine, for multi-host DDS tests (DESIGN.md section 5).

Runs only inside one outer private network and mount namespace, made by the caller with
``unshare --net --mount --propagation private`` (``run_confined`` below does it): a tmpfs on
/run/netns keeps the named namespaces private, one named namespace per host is joined by a
veth pair to a Linux bridge of the outer namespace, with an address from the benchmarking
range 198.18.0.0/15 (RFC 2544) and no default route. No packet can reach a real interface.

Each host also gets its own /dev/shm, shared by that host's processes, as on separate
computers (Fast DDS passes data between the processes of one host through shared memory;
it tells these hosts apart by address, so a link fault cuts them even with one /dev/shm).

Link faults, all on the link of one host:
- ``link_down``/``link_up``: the host's bridge port (kernel);
- ``rate_limit``: ``tc tbf`` on both ends of the link (kernel);
- ``loss``: random drop of a fraction of the frames on both ends, in the kernel: a classic BPF
  classifier (``ld rand``) puts them in an HTB class whose pfifo holds 0 packets. This kernel
  has no netem and no gact action, and no nft/iptables binaries are installed;
- delay: the kernel here cannot delay packets (no netem), so a host made with ``relay=True``
  is linked through a userspace L2 relay (two TAP devices, ``relay`` below) that holds every
  frame for ``set_delay`` seconds in each direction. That delay is the relay's, not the
  kernel's: it adds the scheduling jitter of a Python process (about a millisecond idle).
"""
from __future__ import annotations

import argparse
import contextlib
import ctypes
import fcntl
import heapq
import json
import os
import select
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from typing import Optional, Sequence

PREFIX = '198.18.0.'       # RFC 2544 benchmarking range, never routed
BRIDGE = 'mhbr0'
OUTER_ENV = 'CABLE_VERNIER_MULTIHOST_OUTER'
PR_SET_PDEATHSIG = 1
SKIP_EXIT = 77             # the worker's "cannot build a topology here" exit code
HERE = os.path.dirname(os.path.abspath(__file__))


class TopologyError(RuntimeError):
    pass


def run(*argv: str, check: bool = True) -> subprocess.CompletedProcess:
    result = subprocess.run(argv, capture_output=True, text=True, timeout=20)
    if check and result.returncode != 0:
        raise TopologyError(f'{" ".join(argv)}: {result.stderr.strip() or result.returncode}')
    return result


def unavailable() -> Optional[str]:
    """Why a topology cannot be built from here (None when it can)."""
    if not hasattr(os, 'geteuid') or os.geteuid() != 0:
        return 'needs root (network namespaces, veth, bridge)'
    for tool in ('unshare', 'ip', 'tc', 'mount'):
        if shutil.which(tool) is None:
            return f'{tool} not found'
    probe = subprocess.run(
        ['unshare', '--net', '--mount', '--propagation', 'private', 'sh', '-c',
         'mkdir -p /run/netns && mount -t tmpfs tmpfs /run/netns && ip netns add probe '
         '&& ip link add probe0 type veth peer name probe1 && ip link add probebr type bridge'],
        capture_output=True, text=True, timeout=20)
    if probe.returncode != 0:
        return f'cannot make namespaces, veth or bridge: {probe.stderr.strip()}'
    return None


def run_confined(argv: Sequence[str], timeout: float, env: Optional[dict] = None):
    """Run argv in a new outer private network and mount namespace (the only place a
    topology may be built); returns the CompletedProcess. Raises TimeoutExpired."""
    env = dict(os.environ if env is None else env)
    env[OUTER_ENV] = '1'
    return subprocess.run(['unshare', '--net', '--mount', '--propagation', 'private',
                           '--kill-child', *argv],
                          capture_output=True, text=True, timeout=timeout, env=env)


def die_with_parent() -> None:
    """In a child: SIGKILL when the worker dies (a timed-out run leaves nothing running)."""
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


class Host:
    def __init__(self, topology: 'Topology', name: str, index: int, relay: bool):
        self.topology = topology
        self.name = name
        self.address = f'{PREFIX}{index}'
        self.port = f'mh{name}'          # its link's end on the bridge (outer namespace)
        self.relay = relay
        self.relay_proc: Optional[subprocess.Popen] = None
        self.shm = os.path.join(topology.shm, name)

    def ip(self, *argv: str, check: bool = True) -> subprocess.CompletedProcess:
        return run('ip', 'netns', 'exec', self.name, *argv, check=check)

    def popen(self, argv: Sequence[str], env: dict, **kwargs) -> subprocess.Popen:
        """Start argv on this host (its network namespace, its own /dev/shm)."""
        proc = subprocess.Popen(
            ['ip', 'netns', 'exec', self.name, 'sh', '-c',
             'mount --bind "$0" /dev/shm && exec "$@"', self.shm, *argv],
            env=env, start_new_session=True, preexec_fn=die_with_parent, **kwargs)
        self.topology.procs.append(proc)
        return proc

    # Link faults -------------------------------------------------------------------------
    def link_down(self) -> None:
        run('ip', 'link', 'set', self.port, 'down')

    def link_up(self) -> None:
        run('ip', 'link', 'set', self.port, 'up')

    def bytes_from(self) -> int:
        """Bytes this host has sent into its link (counted at the bridge port)."""
        out = run('ip', '-j', '-s', 'link', 'show', 'dev', self.port).stdout
        return int(json.loads(out)[0]['stats64']['rx']['bytes'])

    def _ends(self):
        """(command prefix, device) for both ends of this host's link."""
        return [((), self.port), (('ip', 'netns', 'exec', self.name), 'eth0')]

    def rate_limit(self, rate: str, burst: str = '4kb', latency: str = '200ms') -> None:
        for prefix, dev in self._ends():
            run(*prefix, 'tc', 'qdisc', 'replace', 'dev', dev, 'root', 'tbf', 'rate', rate,
                'burst', burst, 'latency', latency)

    def loss(self, fraction: float) -> None:
        threshold = int(fraction * 2**32)
        # ld rand; jge threshold -> ret 0 (unclassified: default class 1:1); else 1:2 (drop)
        code = (f'4,32 0 0 {0xfffff000 + 56},53 1 0 {threshold},'
                f'6 0 0 {0x10002},6 0 0 0')
        for prefix, dev in self._ends():
            run(*prefix, 'tc', 'qdisc', 'replace', 'dev', dev, 'root', 'handle', '1:', 'htb',
                'default', '1')
            for cls in ('1:1', '1:2'):
                run(*prefix, 'tc', 'class', 'add', 'dev', dev, 'parent', '1:', 'classid', cls,
                    'htb', 'rate', '10gbit', 'quantum', '60000')
            run(*prefix, 'tc', 'qdisc', 'add', 'dev', dev, 'parent', '1:2', 'pfifo',
                'limit', '0')
            run(*prefix, 'tc', 'filter', 'add', 'dev', dev, 'parent', '1:', 'bpf',
                'bytecode', code, 'classid', '1:2')

    def clear_shaping(self) -> None:
        for prefix, dev in self._ends():
            run(*prefix, 'tc', 'qdisc', 'del', 'dev', dev, 'root', check=False)

    def dropped(self) -> int:
        """Frames dropped by the qdiscs of both ends (loss and rate limit)."""
        total = 0
        for prefix, dev in self._ends():
            out = run(*prefix, 'tc', '-j', '-s', 'qdisc', 'show', 'dev', dev).stdout
            total += sum(q.get('drops', 0) for q in json.loads(out or '[]'))
        return total

    def set_delay(self, seconds: float) -> None:
        """One-way delay of the relay, each direction (only with relay=True)."""
        assert self.relay_proc is not None, f'{self.name} has no relay'
        self.relay_proc.stdin.write(f'{seconds}\n')
        self.relay_proc.stdin.flush()


class Topology:
    """Hosts on one bridge; removes everything it made on exit."""

    def __init__(self, names: Sequence[str], relay: Sequence[str] = ()):
        self.names = list(names)
        self.relay = set(relay)
        self.hosts: dict[str, Host] = {}
        self.procs: list[subprocess.Popen] = []
        self.shm = ''

    def __enter__(self) -> 'Topology':
        # Refuse to touch a real network: only in the outer namespace run_confined made,
        # while nothing but loopback is there.
        if os.environ.get(OUTER_ENV) != '1':
            raise TopologyError(f'{OUTER_ENV} is not set: run through run_confined()')
        if [name for _, name in socket.if_nameindex()] != ['lo']:
            raise TopologyError('not in a fresh network namespace: interfaces '
                                f'{[n for _, n in socket.if_nameindex()]}')
        os.makedirs('/run/netns', exist_ok=True)
        run('mount', '-t', 'tmpfs', 'tmpfs', '/run/netns')
        # One /dev/shm per host, shared by that host's processes (a tmpfs of this mount
        # namespace, gone with it).
        self.shm = tempfile.mkdtemp(prefix='multihost-shm-')
        run('mount', '-t', 'tmpfs', '-o', 'size=256m', 'tmpfs', self.shm)
        try:
            run('ip', 'link', 'set', 'lo', 'up')
            run('ip', 'link', 'add', BRIDGE, 'type', 'bridge')
            run('ip', 'link', 'set', BRIDGE, 'up')
            for index, name in enumerate(self.names, start=1):
                self._add(Host(self, name, index, name in self.relay))
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _add(self, host: Host) -> None:
        self.hosts[host.name] = host
        os.mkdir(host.shm)
        run('ip', 'netns', 'add', host.name)
        if host.relay:
            run('ip', 'tuntap', 'add', 'dev', host.port, 'mode', 'tap')
            host.ip('ip', 'tuntap', 'add', 'dev', 'eth0', 'mode', 'tap')
            host.relay_proc = subprocess.Popen(
                [sys.executable, os.path.join(HERE, 'multihost.py'), 'relay', host.port,
                 host.name, 'eth0'], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                start_new_session=True, preexec_fn=die_with_parent)
            self.procs.append(host.relay_proc)
            if host.relay_proc.stdout.readline().strip() != 'ready':
                raise TopologyError(f'relay for {host.name} did not start')
        else:
            run('ip', 'link', 'add', host.port, 'type', 'veth', 'peer', 'name', 'eth0',
                'netns', host.name)
        run('ip', 'link', 'set', host.port, 'master', BRIDGE, 'up')
        host.ip('ip', 'link', 'set', 'lo', 'up')
        host.ip('ip', 'addr', 'add', f'{host.address}/24', 'dev', 'eth0')
        host.ip('ip', 'link', 'set', 'eth0', 'up')

    def __getitem__(self, name: str) -> Host:
        return self.hosts[name]

    def stop(self, proc: subprocess.Popen, timeout: float = 10.0) -> None:
        started = time.monotonic()
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        if time.monotonic() - started > 1.0:
            print(f'multihost: {proc.args[-8:]} took {time.monotonic() - started:.1f} s to stop',
                  file=sys.stderr)

    def __exit__(self, *exc) -> bool:
        for proc in self.procs:      # all at once: each stops in its own time
            if proc.stdin is not None:
                with contextlib.suppress(OSError):
                    proc.stdin.close()     # the agents and relays end at end of input
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGTERM)
        for proc in reversed(self.procs):
            self.stop(proc)
        for name in self.hosts:
            run('ip', 'netns', 'del', name, check=False)
        for host in self.hosts.values():
            run('ip', 'link', 'del', host.port, check=False)
        run('ip', 'link', 'del', BRIDGE, check=False)
        run('umount', '/run/netns', check=False)
        if self.shm:
            run('umount', self.shm, check=False)
            os.rmdir(self.shm)
        return False


# The relay: a userspace L2 link with a delay ----------------------------------------------
TUNSETIFF = 0x400454ca
IFF_TAP = 0x0002
IFF_NO_PI = 0x1000
CLONE_NEWNET = 0x40000000


def open_tap(name: str) -> int:
    fd = os.open('/dev/net/tun', os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack('16sH', name.encode(), IFF_TAP | IFF_NO_PI))
    return fd


def relay(outer_tap: str, netns: str, inner_tap: str) -> None:
    """Forward frames between a TAP of this namespace and one of netns, each held for the
    delay read from stdin (seconds, one per line; 0 at start)."""
    outer = open_tap(outer_tap)
    with open(f'/run/netns/{netns}') as ns:
        if ctypes.CDLL(None, use_errno=True).setns(ns.fileno(), CLONE_NEWNET) != 0:
            raise OSError(ctypes.get_errno(), f'setns {netns}')
    inner = open_tap(inner_tap)
    peer = {outer: inner, inner: outer}
    delay = 0.0
    queue: list = []          # (due, seq, fd, frame)
    seq = 0
    print('ready', flush=True)
    control = sys.stdin.fileno()
    while True:
        now = time.monotonic()
        while queue and queue[0][0] <= now:
            _, _, fd, frame = heapq.heappop(queue)
            with contextlib.suppress(BlockingIOError, OSError):
                os.write(fd, frame)
        wait = max(0.0, queue[0][0] - now) if queue else 1.0
        ready, _, _ = select.select([outer, inner, control], [], [], wait)
        for fd in ready:
            if fd == control:
                line = sys.stdin.readline()
                if not line:
                    return
                delay = float(line)
                continue
            while True:
                try:
                    frame = os.read(fd, 65536)
                except BlockingIOError:
                    break
                seq += 1
                heapq.heappush(queue, (time.monotonic() + delay, seq, peer[fd], frame))


if __name__ == '__main__':
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    relay_args = sub.add_parser('relay', help='L2 relay with a delay (used by Topology)')
    relay_args.add_argument('outer_tap')
    relay_args.add_argument('netns')
    relay_args.add_argument('inner_tap')
    args = parser.parse_args()
    relay(args.outer_tap, args.netns, args.inner_tap)

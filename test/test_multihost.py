"""Winches on separate hosts (issue 15): network namespaces on one bridge, inside one outer
private namespace made by the test (test/multihost.py; no packet can leave the machine).

Hosts: a = winch_sim + winch_estimator of /winch1, b = the same for /winch2, c = the
operator's rclpy client (test/multihost_agent.py). Each scenario runs in its own
``unshare --net --mount --propagation private`` (test/multihost_worker.py, which prints the
figures; run it from a shell to see them) and is bounded by a timeout.

Faults: host a's bridge port down for 2 s and a tbf rate limit (kernel); 5 % loss each way on
host c's link (kernel: a classic-BPF classifier into a 0-packet pfifo, as this kernel has no
netem and no nft/iptables tools are installed); 20 ms delay each way on host c's link,
emulated by the test's userspace L2 relay (two TAP devices), since the kernel cannot delay.
Nothing here asserts a timing: waits are on conditions with generous limits.
"""
import functools

import pytest

from multihost_worker import run_scenario


@functools.lru_cache(maxsize=None)
def scenario(name):
    outcome = run_scenario(name)
    if isinstance(outcome, str):
        pytest.skip(f'no multi-host topology here: {outcome}')
    print(name, outcome)
    assert 'error' not in outcome, (outcome['error'], outcome.get('logs'))
    return outcome


def assert_brought_up(result):
    assert result['discovery']['ok']
    for name, answer in result['auto_init'].items():
        assert answer['done'] and answer['success'], (name, answer)
        assert answer['message'].startswith('identified: length'), answer['message']
    assert all(result['lengths_at_operator'].values()), result['lengths_at_operator']


def timed_out_cleanly(call, timeout):
    # Not answered, and the client's own timeout returned it (no hang).
    return not call['done'] and call['elapsed'] < timeout + 5.0


def test_subnet_discovery_and_a_link_down_for_2_s():
    result = scenario('subnet')
    assert_brought_up(result)
    fault = result['link_down']
    # The link really was cut: nothing of /winch1 reached the operator for most of it.
    assert fault['gap_at_operator'] >= 1.5, fault
    assert timed_out_cleanly(fault['call_during'], 1.0), fault['call_during']
    # The winch kept tracking on its own host, and the other winch kept reaching c.
    assert fault['local_lengths_during'] > 0 and fault['other_winch_lengths_during'] > 0
    assert fault['recovered'], fault
    assert fault['call_after']['done'] and fault['call_after']['success'], fault


def test_subnet_a_rate_limited_link():
    fault = scenario('subnet')['rate_limit']
    assert fault['qdisc_drops'] > 0, fault          # the limit bit
    assert fault['local_lengths_per_s'] > 0, fault
    call = fault['call_during']
    assert call['done'] or timed_out_cleanly(call, 5.0), call
    assert fault['lengths_per_s_limited'] > 0, fault
    assert fault['recovered'], fault                # latency back under 0.1 s


def test_static_peers_over_a_lossy_delayed_link():
    result = scenario('static_peers')
    assert_brought_up(result)
    fault = result['lossy']
    assert fault['qdisc_drops'] > 0, fault           # the loss was applied
    calls = [answer for round_ in fault['calls'] for answer in round_.values()]
    assert all(call['done'] or timed_out_cleanly(call, 10.0) for call in calls), calls
    assert any(call['done'] and call['success'] for call in calls), calls
    for topic in ('/winch1/cable_length', '/winch2/cable_length'):
        for key in (topic, f'{topic} best effort'):
            assert fault[key]['lengths_per_s'] > 0, (key, fault[key])
            # Every length crossed the relay's 20 ms (the delay was applied).
            assert fault[key]['latency_median'] >= 0.02, (key, fault[key])
    assert fault['local_lengths_per_s'] > 0


def test_fast_dds_discovery_server():
    result = scenario('server')
    assert_brought_up(result)
    assert result['server_alive']

"""Who may move a drum (doc/deployment.md, section "Who may move a drum").

- A process on another ROS_DOMAIN_ID, or in another network namespace, neither sees nor calls
  a winch (real rclpy graphs, the operator's command as a program).
- The shipped SROS2 policy (config/security/policy.xml, one profile file per node in
  config/security/nodes/) grants each node exactly the topics and services it creates: the
  nodes are started in-process and their publishers, subscriptions, services and clients
  listed with rclpy's graph API, so the policy cannot drift from the code.
- An encrypted graph runs only where SROS2 and a Fast DDS with security plugins exist; here
  (the pip wheels) it is skipped with the reason found.

``python test/test_security.py`` prints what each node of the policy creates.
"""
import os
from pathlib import Path
import random
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
import xml.etree.ElementTree as ET

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

ROOT = Path(__file__).resolve().parent.parent
POLICY = ROOT / 'config' / 'security' / 'policy.xml'
XI = '{http://www.w3.org/2001/XInclude}include'
PROGRAM = [sys.executable, '-m', 'cable_vernier.cli']
KINDS = ('publish', 'subscribe', 'reply', 'request')


# --- the policy, read as sros2 reads it -----------------------------------------------------

def resolve(name, ns, node):
    """A policy name as sros2 expands it (templates/dds/permissions.xsl): absolute as is,
    ~ private to the node, otherwise relative to the profile's namespace."""
    base = ns if ns.endswith('/') else ns + '/'
    if name.startswith('/'):
        return name
    if name.startswith('~'):
        return base + node + name[1:]
    return base + name


def included(element, where):
    """The children of a profile with its xi:include elements replaced by the included
    profile's children (sros2 runs lxml's xinclude with xpointer(/profile/*))."""
    out = []
    for child in element:
        if child.tag == XI:
            assert child.get('xpointer') == 'xpointer(/profile/*)', child.attrib
            path = (where.parent / child.get('href')).resolve()
            root = ET.parse(path).getroot()
            assert root.tag == 'profile', path
            out.extend(included(root, path))
        else:
            out.append(child)
    return out


def read_policy(path=POLICY):
    """{enclave path: {(ns, node): {kind: set of resolved names}}}; checks the structure
    against sros2's policy.xsd (version 0.2.0, enclaves/enclave/profiles/profile, topics with
    publish/subscribe, services with reply/request, ALLOW only)."""
    root = ET.parse(path).getroot()
    assert root.tag == 'policy' and root.get('version') == '0.2.0'
    assert [c.tag for c in root] == ['enclaves']
    policy = {}
    for enclave in root.find('enclaves'):
        assert enclave.tag == 'enclave' and enclave.get('path', '').startswith('/')
        assert enclave.get('path') not in policy, f'enclave {enclave.get("path")} twice'
        profiles = {}
        assert [c.tag for c in enclave] == ['profiles']
        for profile in enclave.find('profiles'):
            assert profile.tag == 'profile', profile.tag
            ns, node = profile.get('ns'), profile.get('node')
            assert ns and node and ns.startswith('/'), profile.attrib
            grants = profiles.setdefault((ns, node), {k: set() for k in KINDS})
            for rules in included(profile, path):
                assert rules.tag in ('topics', 'services'), rules.tag
                allowed = {'topics': ('publish', 'subscribe'),
                           'services': ('reply', 'request')}[rules.tag]
                assert rules.attrib and set(rules.attrib) <= set(allowed), rules.attrib
                assert set(rules.attrib.values()) == {'ALLOW'}, rules.attrib
                item = rules.tag[:-1]
                for entry in rules:
                    assert entry.tag == item and entry.text and entry.text.strip(), entry
                    for kind in rules.attrib:
                        grants[kind].add(resolve(entry.text.strip(), ns, node))
        policy[enclave.get('path')] = profiles
    return policy


# --- what the nodes create ------------------------------------------------------------------

def entities(observer, executor, name, ns):
    """{kind: names} of one node, read from the graph until two reads 0.3 s apart agree."""
    def read():
        return {
            'publish': {t for t, _ in observer.get_publisher_names_and_types_by_node(name, ns)},
            'subscribe': {t for t, _ in
                          observer.get_subscriber_names_and_types_by_node(name, ns)},
            'reply': {s for s, _ in observer.get_service_names_and_types_by_node(name, ns)},
            'request': {s for s, _ in observer.get_client_names_and_types_by_node(name, ns)}}
    last, same = None, 0
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline:
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        try:
            now = read()
        except Exception:  # noqa: BLE001 - not in the graph yet
            continue
        # three reads alike (0.9 s): one pair agreed once on a half-read node on a loaded
        # machine (its subscriptions, not yet its publishers)
        same = same + 1 if now == last else 0
        if same >= 2 and any(now.values()):
            return now
        last = now
    raise AssertionError(f'{ns}/{name}: graph never settled ({last})')


def make_nodes(context, profiles):
    """A node per (ns, node) of the policy's node profiles, as deployed (use_sim_time true so
    /clock is among them, as for bag replay); returns [(ns, name, node or client)]."""
    from cable_vernier.app.bringup import bridge_parameters, load_bringup
    from cable_vernier.can.bridge_node import CanBridgeNode
    from cable_vernier.ros.estimator_node import EstimatorNode
    from cable_vernier.ros.monitor_node import MonitorNode
    from cable_vernier.ros.sim_node import SimNode
    sim_time = [Parameter('use_sim_time', value=True)]
    made = []
    for ns, name in profiles:
        if name == 'winch_estimator':
            node = EstimatorNode(context=context, namespace=ns, parameter_overrides=sim_time)
        elif name == 'winch_sim':
            node = SimNode(context=context, namespace=ns, parameter_overrides=sim_time)
        elif name == 'can_bridge':
            values = bridge_parameters(load_bringup('config/bringup_cdpr4_can.yaml'))
            values.update(interface='virtual', channel=f'policy-{uuid.uuid4().hex[:8]}',
                          bitrate=0)
            node = CanBridgeNode(context=context, namespace=ns, parameter_overrides=[
                *sim_time, *[Parameter(k, value=v) for k, v in values.items()]])
        elif name == 'cdpr_monitor':
            # the robot of the bring-up file's monitor section, which the policy serves
            robot = load_bringup('config/bringup_cdpr4.yaml').monitor['robot']
            node = MonitorNode(context=context, namespace=ns, parameter_overrides=[
                *sim_time, Parameter('robot', value=robot)])
        else:
            raise AssertionError(f'no node kind for profile {ns} {name}')
        made.append((ns, name, node))
    return made


def operator_entities(winches):
    """The operator command's node while it auto-initializes ``winches`` (its clients, the
    ~/reset clients that abort, its progress subscriptions)."""
    from cable_vernier.ros.operator_client import node_path, OperatorClient
    with OperatorClient() as client:
        calls = client.open_calls([node_path(w) for w in winches], 'auto_init', follow=True)
        try:
            return entities(client.node, client.executor, client.node.get_name(), '/')
        finally:
            client.close_calls(calls)


def node_entities(policy):
    """{(enclave, ns, node): created names} for every node profile of the policy's per-node
    enclaves, and {enclave: names} for the operator."""
    context = rclpy.Context()
    # A domain of their own: a node of an earlier test with the same name (a process still
    # going, a participant whose lease has not run out) would answer the lookups by name.
    rclpy.init(context=context, domain_id=random.Random(os.getpid() + 2).randrange(100, 200))
    executor = SingleThreadedExecutor(context=context)
    observer = rclpy.create_node('policy_observer', context=context)
    executor.add_node(observer)
    wanted = sorted({key for profiles in policy.values() for key in profiles
                     if key[1] != 'cable_vernier_operator'})
    found = {}
    made = []
    try:
        made = make_nodes(context, wanted)
        for _, _, node in made:
            executor.add_node(node)
        for ns, name, _ in made:
            found[ns, name] = entities(observer, executor, name, ns)
    finally:
        for _, _, node in made:
            executor.remove_node(node)
            node.destroy_node()
        executor.remove_node(observer)
        observer.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return found


# --- tests ----------------------------------------------------------------------------------

def test_every_node_of_the_policy_is_granted_exactly_what_it_creates():
    policy = read_policy()
    created = node_entities(policy)
    assert created, 'no node profile in the policy'
    for enclave, profiles in policy.items():
        for key, grants in profiles.items():
            if key[1] == 'cable_vernier_operator':
                continue
            for kind in KINDS:
                missing = created[key][kind] - grants[kind]
                extra = grants[kind] - created[key][kind]
                assert not missing, f'{enclave} {key}: {kind} not granted: {sorted(missing)}'
                assert not extra, f'{enclave} {key}: {kind} granted, never used: {sorted(extra)}'


def test_the_operator_enclave_is_exactly_what_cable_vernier_auto_init_uses():
    policy = read_policy()
    grants = policy['/cable_vernier/operator']
    namespaces = sorted(ns for ns, _ in grants)
    assert namespaces == ['/winch1', '/winch2', '/winch3', '/winch4']
    union = {k: set().union(*(g[k] for g in grants.values())) for k in KINDS}
    assert union == operator_entities(namespaces)


def test_each_process_enclave_holds_the_profiles_of_its_nodes():
    # The per-node enclaves (one process per node, e.g. one computer per winch) and the
    # bring-up enclaves (every node of config/bringup_cdpr4*.yaml in one process) grant the
    # same per-node profiles: a node's rights do not depend on how it is started.
    policy = read_policy()
    single = {}
    for enclave, profiles in policy.items():
        if enclave in ('/cable_vernier/bringup', '/cable_vernier/bringup_can'):
            continue
        for key, grants in profiles.items():
            if key[1] != 'cable_vernier_operator':
                assert len(profiles) == 1, f'{enclave}: one node per process enclave'
                single[key] = grants
    winches = [f'/winch{i}' for i in range(1, 5)]
    expected = {
        '/cable_vernier/bringup': {(ns, n) for ns in winches
                                   for n in ('winch_estimator', 'winch_sim')}
        | {('/', 'cdpr_monitor')},
        '/cable_vernier/bringup_can': {(ns, 'winch_estimator') for ns in winches}
        | {('/', 'can_bridge')}}
    for enclave, keys in expected.items():
        assert set(policy[enclave]) == keys, enclave
        for key in keys:
            assert policy[enclave][key] == single[key], (enclave, key)


def test_the_monitor_enclave_meets_the_estimators_and_cannot_move_a_drum():
    # Statically, across profiles: cdpr_monitor reads what every winch_estimator of the
    # robot publishes and publishes only priors the estimators may read; it has no drum
    # command and no service call (it may not move a drum), for exactly the robot's winches.
    from cable_vernier.app.bringup import load_bringup
    from cable_vernier.config_file import load_robot
    policy = read_policy()
    monitor = policy['/cable_vernier/cdpr_monitor'][('/', 'cdpr_monitor')]
    robot = load_robot(load_bringup(str(ROOT / 'config' / 'bringup_cdpr4.yaml')).monitor['robot'])
    winches = {f'/{n}' for n in robot.names}
    for topic in monitor['subscribe'] | monitor['publish']:
        ns = topic.rsplit('/', 1)[0]
        assert ns in winches or ns == '', f'{topic}: not a winch of {robot.name}'
    assert not monitor['request'] and not any('drum_velocity_command' in t
                                              for t in monitor['publish'])
    for ns in sorted(winches):
        estimator = policy[f'/cable_vernier{ns}/winch_estimator'][(ns, 'winch_estimator')]
        read = {t for t in monitor['subscribe'] if t.startswith(ns + '/')}
        assert read == {f'{ns}/cable_length', f'{ns}/cable_length_sigma',
                        f'{ns}/vernier_events'}, read
        assert read <= estimator['publish']
        given = {t for t in monitor['publish'] if t.startswith(ns + '/')}
        assert given == {f'{ns}/strain_prior', f'{ns}/length_prior'}, given
        assert given <= estimator['subscribe']
    assert {'/platform_pose', '/platform_residuals', '/diagnostics'} <= monitor['publish']


def test_a_policy_that_names_a_topic_the_node_lacks_is_caught(tmp_path):
    # The comparison above can fail: a policy granting one more topic differs.
    text = POLICY.read_text(encoding='utf-8')
    shutil.copytree(POLICY.parent / 'nodes', tmp_path / 'nodes')
    nodes = tmp_path / 'nodes' / 'winch_estimator.xml'
    nodes.write_text(nodes.read_text(encoding='utf-8').replace(
        '<topic>cable_length</topic>', '<topic>cable_length</topic><topic>extra</topic>'),
        encoding='utf-8')
    (tmp_path / 'policy.xml').write_text(text, encoding='utf-8')
    changed = read_policy(tmp_path / 'policy.xml')
    original = read_policy()
    key = ('/winch1', 'winch_estimator')
    enclave = '/cable_vernier/winch1/winch_estimator'
    assert changed[enclave][key]['publish'] - original[enclave][key]['publish'] == \
        {'/winch1/extra'}


def winches_process(domain, env_extra=None):
    """One winch (estimator + simulator) as a bring-up process on ROS_DOMAIN_ID ``domain``."""
    path = Path(tempfile.mkdtemp(prefix='cv_security_')) / 'one.yaml'
    path.write_text('common: {config_file: paper29, rate: 100.0}\n'
                    'winches:\n  - name: winch1\n'
                    '    estimator: {auto_init: {velocity: 8.0}}\n'
                    '    sim: {sim: {initial_length: 25.0}}\n', encoding='utf-8')
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), **(env_extra or {})}
    return subprocess.Popen([*PROGRAM, 'bringup', str(path), '--duration', '120'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)


def operator(args, domain, prefix=(), timeout=90):
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain)}
    return subprocess.run([*prefix, *PROGRAM, *args], env=env, capture_output=True,
                          text=True, timeout=timeout)


def stop(process):
    process.terminate()
    try:
        process.wait(20)
    except subprocess.TimeoutExpired:
        process.kill()


def test_another_domain_id_can_neither_see_nor_call_the_winch():
    domain = random.Random(os.getpid()).randrange(10, 90)
    winch = winches_process(domain)
    try:
        # The stranger first, while the winch is up (checked below by the same command).
        stranger = operator(['auto-init', '--all', '--discovery-time', '4'], domain + 1)
        assert stranger.returncode == 1, stranger.stdout + stranger.stderr
        assert f'ROS_DOMAIN_ID={domain + 1}' in stranger.stderr, stranger.stderr
        named = operator(['auto-init', 'winch1', '--discovery-time', '4'], domain + 1)
        assert named.returncode == 1 and '/winch1: NOT FOUND' in named.stdout, named.stdout
        # The same command on the winch's domain moves it.
        friend = operator(['auto-init', '--all', '--discovery-time', '4'], domain)
        assert friend.returncode == 0, friend.stdout + friend.stderr
        assert '/winch1: ok: identified' in friend.stdout, friend.stdout
    finally:
        stop(winch)


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which('unshare') is None,
                    reason='a network namespace of its own needs root and unshare')
def test_another_network_namespace_can_neither_see_nor_call_the_winch():
    domain = random.Random(os.getpid() + 1).randrange(10, 90)
    winch = winches_process(domain)
    try:
        outside = operator(['auto-init', 'winch1', '--discovery-time', '4'], domain,
                           prefix=['unshare', '--net', '--', 'sh', '-c',
                                   'ip link set lo up && exec "$@"', 'sh'])
        assert outside.returncode == 1 and '/winch1: NOT FOUND' in outside.stdout, \
            outside.stdout + outside.stderr
        inside = operator(['reset', 'winch1', '--discovery-time', '4'], domain)
        assert inside.returncode == 0, inside.stdout + inside.stderr
    finally:
        stop(winch)


# --- an encrypted graph, where it can run ---------------------------------------------------

def fast_dds_security():
    """None when the Fast DDS library rclpy loads has the security plugins, else why not."""
    if os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp':
        return f'written for Fast DDS, RMW_IMPLEMENTATION is {os.environ["RMW_IMPLEMENTATION"]}'
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with open('/proc/self/maps', encoding='utf-8') as maps:
            libraries = sorted({line.split()[-1] for line in maps
                                if 'libfastrtps' in line or 'libfastdds' in line})
    finally:
        rclpy.try_shutdown(context=context)
    if not libraries:
        return 'no Fast DDS library loaded by rclpy'
    for library in libraries:
        with open(library, 'rb') as f:
            if b'PKI-DH' in f.read():     # the builtin authentication plugin, DDS:Auth:PKI-DH
                return None
    return (f'the Fast DDS that rclpy loads ({", ".join(libraries)}) has no security plugins '
            '(no DDS:Auth:PKI-DH in it: built without SECURITY)')


def security_support():
    """None when SROS2 and a Fast DDS with its security plugins are here, else the reasons."""
    reasons = [fast_dds_security()]
    try:
        import sros2.api  # noqa: F401
    except ImportError:
        reasons.append('sros2 is not installed (a full ROS 2 install has it)')
    if shutil.which('ros2') is None:
        reasons.append('no ros2 command (ros2 security create_keystore ...)')
    reasons = [r for r in reasons if r]
    return '; '.join(reasons) if reasons else None


def test_an_encrypted_graph_lets_the_operator_in_and_keeps_strangers_out(tmp_path):
    reason = security_support()
    if reason is not None:
        pytest.skip(reason)
    keystore = tmp_path / 'keystore'
    domain = random.Random(os.getpid() + 2).randrange(10, 90)
    # The governance and permissions name the domain: sros2 takes ROS_DOMAIN_ID.
    tools = {**os.environ, 'ROS_DOMAIN_ID': str(domain)}
    sros2 = ['ros2', 'security']
    subprocess.run([*sros2, 'create_keystore', str(keystore)], check=True, env=tools)
    for enclave in ('/cable_vernier/bringup', '/cable_vernier/operator'):
        subprocess.run([*sros2, 'create_enclave', str(keystore), enclave], check=True,
                       env=tools)
        subprocess.run([*sros2, 'create_permission', str(keystore), enclave, str(POLICY)],
                       check=True, env=tools)
    secure = {'ROS_SECURITY_KEYSTORE': str(keystore), 'ROS_SECURITY_ENABLE': 'true',
              'ROS_SECURITY_STRATEGY': 'Enforce'}
    bringup = [*PROGRAM, 'bringup', 'config/bringup_cdpr4.yaml', '--duration', '120',
               '--ros-args', '--enclave', '/cable_vernier/bringup']
    winch = subprocess.Popen(bringup, env={**os.environ, **secure,
                                           'ROS_DOMAIN_ID': str(domain)}, cwd=ROOT)
    try:
        env = {**os.environ, **secure, 'ROS_DOMAIN_ID': str(domain),
               'ROS_SECURITY_ENCLAVE_OVERRIDE': '/cable_vernier/operator'}
        friend = subprocess.run([*PROGRAM, 'reset', 'winch1', '--discovery-time', '8'],
                                env=env, capture_output=True, text=True, timeout=60)
        assert friend.returncode == 0, friend.stdout + friend.stderr
        plain = {k: v for k, v in os.environ.items() if not k.startswith('ROS_SECURITY')}
        stranger = subprocess.run([*PROGRAM, 'reset', 'winch1', '--discovery-time', '8'],
                                  env={**plain, 'ROS_DOMAIN_ID': str(domain)},
                                  capture_output=True, text=True, timeout=60)
        assert stranger.returncode == 1 and 'NOT FOUND' in stranger.stdout, stranger.stdout
    finally:
        stop(winch)


if __name__ == '__main__':
    import cable_vernier.ros  # noqa: F401 - confines discovery
    wanted = {}
    for w in ('/winch1',):
        for n in ('winch_estimator', 'winch_sim'):
            wanted[w, n] = None
    wanted['/', 'can_bridge'] = None
    wanted['/', 'cdpr_monitor'] = None
    fake = {'/x': wanted}
    for key, names in node_entities(fake).items():
        print(key)
        for kind in KINDS:
            print(f'  {kind}: {sorted(names[kind])}')
    print('operator', operator_entities(['/winch1']))

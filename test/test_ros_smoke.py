"""Smoke test of the ROS 2 chain: wheels, DDS on loopback, topics and services, in-process
and across processes."""
import os
import socket
import subprocess
import sys
import textwrap

from ros_helpers import RosContext, spin_until
from std_msgs.msg import String
from std_srvs.srv import Trigger


def test_discovery_is_confined():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    if os.geteuid() == 0:
        assert [name for _, name in socket.if_nameindex()] == ['lo']


def test_publish_receive_and_trigger_in_process():
    with RosContext() as ros:
        talker = ros.node('smoke_talker')
        listener = ros.node('smoke_listener')
        received = []
        listener.create_subscription(String, 'smoke_chatter',
                                     lambda m: received.append(m.data), 10)
        pub = talker.create_publisher(String, 'smoke_chatter', 10)
        talker.create_service(Trigger, 'smoke_trigger', lambda req, resp: setattr(
            resp, 'success', True) or setattr(resp, 'message', 'pong') or resp)

        def publish_and_check():
            pub.publish(String(data='hello'))
            return bool(received)
        assert spin_until(ros.executor, publish_and_check)
        assert received[0] == 'hello'

        client = listener.create_client(Trigger, 'smoke_trigger')
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(Trigger.Request())
        assert spin_until(ros.executor, future.done)
        assert future.result().success and future.result().message == 'pong'


SERVER = textwrap.dedent('''
    import sys
    import cable_vernier.ros  # confines discovery
    import rclpy
    from std_srvs.srv import Trigger
    rclpy.init()
    node = rclpy.create_node('smoke_server')
    def answer(request, response):
        response.success = True
        response.message = 'from another process'
        return response
    node.create_service(Trigger, 'smoke_remote_trigger', answer)
    print('ready', flush=True)
    try:
        rclpy.spin(node)
    except Exception:
        pass
''')


def test_trigger_across_processes():
    server = subprocess.Popen([sys.executable, '-c', SERVER], stdout=subprocess.PIPE, text=True)
    try:
        assert server.stdout.readline().strip() == 'ready'
        with RosContext() as ros:
            node = ros.node('smoke_client')
            client = node.create_client(Trigger, 'smoke_remote_trigger')
            assert client.wait_for_service(timeout_sec=15.0), 'discovery across processes'
            future = client.call_async(Trigger.Request())
            assert spin_until(ros.executor, future.done)
            assert future.result().message == 'from another process'
    finally:
        # (what is tested is the call; a loaded machine has let the server miss SIGTERM)
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait(timeout=10)

"""CAN adapters: the DBC codec (with its mapping files), the bridge's frame logic, simulated
CAN devices, the CANopen side (``cia402`` state machine, ``canopen_master`` without ROS,
``canopen_devices`` simulated CiA 406 / 402 LocalNodes), the bridge node.

Importing this package does not import rclpy; only ``bridge_node``, ``canopen_bridge`` and
``sim_node`` do.
"""

"""CAN adapters: the DBC codec, the bridge's frame logic, simulated CAN devices, the bridge node.

Importing this package does not import rclpy; only ``bridge_node`` and ``demo_path`` do.
"""

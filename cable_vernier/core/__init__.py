"""The core: pure Python + numpy. No rclpy, no python-can, no file-format library here."""

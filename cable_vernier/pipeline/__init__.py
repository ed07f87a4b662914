"""From messages to the core and back, without rclpy and without side effects on import:
message conversion (``conversions``) and the per-winch pipeline (``winch``) that the live
node and bag replay share. Messages may be rclpy's or rosbags' (same field names)."""

"""The bring-up and demo application: many winches' nodes (ROS, CAN, simulated) in one
process. Above ``ros`` and ``can``; below ``commands``."""

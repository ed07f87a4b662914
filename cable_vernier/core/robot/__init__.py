"""The robot: its description, forward kinematics with uncertainty, the consistency of the
cables and the platform's statics (numpy only; doc/robot.md)."""

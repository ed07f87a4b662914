<?xml version="1.0" encoding="UTF-8"?>
<!-- can_bridge (cable_vernier/can/bridge_node.py) in the root namespace, serving the winches
     of config/bringup_cdpr4_can.yaml (parameter winches: winch1..winch4); another robot
     lists its own winches here. A bridge with CANopen drives and encoders (parameters
     canopen_*) also publishes winchN/drive_fault, replies to winchN/drive_fault_reset and
     requests winchN/winch_estimator/reset (encoder_restart_service). -->
<profile xmlns:xi="http://www.w3.org/2001/XInclude">
  <xi:include href="common.xml" xpointer="xpointer(/profile/*)"/>
  <topics publish="ALLOW">
    <topic>winch1/joint_states</topic>
    <topic>winch1/color_readings</topic>
    <topic>winch2/joint_states</topic>
    <topic>winch2/color_readings</topic>
    <topic>winch3/joint_states</topic>
    <topic>winch3/color_readings</topic>
    <topic>winch4/joint_states</topic>
    <topic>winch4/color_readings</topic>
    <topic>/diagnostics</topic>
  </topics>
  <topics subscribe="ALLOW">
    <topic>winch1/drum_velocity_command</topic>
    <topic>winch2/drum_velocity_command</topic>
    <topic>winch3/drum_velocity_command</topic>
    <topic>winch4/drum_velocity_command</topic>
  </topics>
</profile>

<?xml version="1.0" encoding="UTF-8"?>
<!-- winch_sim (cable_vernier/ros/sim_node.py), names relative to the winch's namespace. -->
<profile xmlns:xi="http://www.w3.org/2001/XInclude">
  <xi:include href="common.xml" xpointer="xpointer(/profile/*)"/>
  <topics publish="ALLOW">
    <topic>joint_states</topic>
    <topic>color_readings</topic>
    <topic>true_cable_length</topic>
  </topics>
  <topics subscribe="ALLOW">
    <topic>drum_velocity_command</topic>
    <topic>true_strain</topic>
  </topics>
</profile>

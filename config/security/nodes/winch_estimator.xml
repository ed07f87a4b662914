<?xml version="1.0" encoding="UTF-8"?>
<!-- winch_estimator (cable_vernier/ros/estimator_node.py), names relative to the winch's
     namespace: the profile's ns. It alone may be asked to move the drum (~/auto_init). -->
<profile xmlns:xi="http://www.w3.org/2001/XInclude">
  <xi:include href="common.xml" xpointer="xpointer(/profile/*)"/>
  <topics publish="ALLOW">
    <topic>cable_length</topic>
    <topic>cable_length_sigma</topic>
    <topic>vernier_events</topic>
    <topic>drum_velocity_command</topic>
    <topic>/diagnostics</topic>
  </topics>
  <topics subscribe="ALLOW">
    <topic>joint_states</topic>
    <topic>color_readings</topic>
    <topic>strain_prior</topic>
    <topic>length_prior</topic>
    <topic>drive_fault</topic>
  </topics>
  <services reply="ALLOW">
    <service>~/auto_init</service>
    <service>~/reset</service>
  </services>
</profile>

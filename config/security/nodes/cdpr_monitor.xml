<?xml version="1.0" encoding="UTF-8"?>
<!-- cdpr_monitor (cable_vernier/ros/monitor_node.py) in the root namespace, over the winches
     of its robot description (config/robots/cdpr4.yaml: winch1..winch4); another robot
     lists its own winches here. It reads every winch's length and sigma, its vernier_events
     (refine_stiffness: the EA refined from the accepted events) and the winches' /diagnostics; it publishes the platform's pose and residuals, each winch's strain and
     length priors (which the estimators follow) and its own /diagnostics. It may not move
     a drum: no drum_velocity_command, no ~/auto_init request. -->
<profile xmlns:xi="http://www.w3.org/2001/XInclude">
  <xi:include href="common.xml" xpointer="xpointer(/profile/*)"/>
  <topics publish="ALLOW">
    <topic>platform_pose</topic>
    <topic>platform_residuals</topic>
    <topic>winch1/strain_prior</topic>
    <topic>winch1/length_prior</topic>
    <topic>winch2/strain_prior</topic>
    <topic>winch2/length_prior</topic>
    <topic>winch3/strain_prior</topic>
    <topic>winch3/length_prior</topic>
    <topic>winch4/strain_prior</topic>
    <topic>winch4/length_prior</topic>
    <topic>/diagnostics</topic>
  </topics>
  <topics subscribe="ALLOW">
    <topic>winch1/cable_length</topic>
    <topic>winch1/cable_length_sigma</topic>
    <topic>winch1/vernier_events</topic>
    <topic>winch2/cable_length</topic>
    <topic>winch2/cable_length_sigma</topic>
    <topic>winch2/vernier_events</topic>
    <topic>winch3/cable_length</topic>
    <topic>winch3/cable_length_sigma</topic>
    <topic>winch3/vernier_events</topic>
    <topic>winch4/cable_length</topic>
    <topic>winch4/cable_length_sigma</topic>
    <topic>winch4/vernier_events</topic>
    <topic>/diagnostics</topic>
  </topics>
</profile>

<?xml version="1.0" encoding="UTF-8"?>
<!-- The operator's command (cable-vernier auto-init / reset, cable_vernier/ros/
     operator_client.py) towards one winch: the profile's ns is the winch's namespace.
     Its node has no parameter services and no rosout (nothing here depends on its name). -->
<profile>
  <topics publish="ALLOW">
    <topic>/parameter_events</topic>
  </topics>
  <topics subscribe="ALLOW">
    <topic>cable_length</topic>
    <topic>/diagnostics</topic>
  </topics>
  <services request="ALLOW">
    <service>winch_estimator/auto_init</service>
    <service>winch_estimator/reset</service>
  </services>
</profile>

<?xml version="1.0" encoding="UTF-8"?>
<!-- What every rclpy node of cable_vernier creates besides its own topics and services:
     logging, parameter events, /clock (use_sim_time, e.g. with a bag), the parameter and
     type-description services. Included by the other profiles of this directory. -->
<profile>
  <topics publish="ALLOW">
    <topic>/rosout</topic>
    <topic>/parameter_events</topic>
  </topics>
  <topics subscribe="ALLOW">
    <topic>/clock</topic>
  </topics>
  <services reply="ALLOW">
    <service>~/describe_parameters</service>
    <service>~/get_parameter_types</service>
    <service>~/get_parameters</service>
    <service>~/get_type_description</service>
    <service>~/list_parameters</service>
    <service>~/set_parameters</service>
    <service>~/set_parameters_atomically</service>
  </services>
</profile>

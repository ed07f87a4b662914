<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cable_vernier</name>
  <version>0.1.0</version>
  <description>
    Cable length measurement for large cable-driven parallel robots: coloured marks on the
    cable in a De Bruijn sequence, colour sensors in the mast and the Vernier principle
    (Merlet, CableCon 2019). Design toolkit, initialization filters, drum-radius-updating
    length estimator, simulator and per-winch ROS 2 nodes.
  </description>
  <maintainer email="dev@cable-vernier.invalid">cable_vernier developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-cantools</exec_depend>
  <exec_depend version_gte="2.4" version_lt="2.5">python3-canopen</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend version_gte="0.11.9" version_lt="0.12">python3-rosbags</exec_depend>

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend version_gte="1.6" version_lt="2">python3-mcap</test_depend>
  <test_depend version_gte="0.6" version_lt="0.7">python3-mcap-ros2-support</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

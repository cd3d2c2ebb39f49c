<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_lockstep</name>
  <version>0.1.0</version>
  <description>The lockstep runtime every node of the graph runs on: the graph node base, the start and end handshake, the run token, the simulated clock, tick inputs, checked parameters, in-process delivery and the process runner.</description>
  <maintainer email="maintainers@quad-mrac.invalid">quad-mrac maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>quad_msgs_py</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- rosdep keys ending in -pip: ros2_ws/rosdep.yaml (rosdistro has none for Ubuntu 24.04) -->
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_run</name>
  <version>0.1.0</version>
  <description>One run's configuration: every node's parameters from one ROS 2 parameter file, the shipped configs and docs (share/quad_run/), and the generated parameter reference.</description>
  <maintainer email="maintainers@quad-mrac.invalid">quad-mrac maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>quad_msgs_py</exec_depend>
  <exec_depend>quad_sim</exec_depend>
  <exec_depend>quad_mrac</exec_depend>
  <exec_depend>quad_bag</exec_depend>
  <!-- rosdep keys ending in -pip: ros2_ws/rosdep.yaml (rosdistro has none for Ubuntu 24.04) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

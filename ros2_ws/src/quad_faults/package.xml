<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_faults</name>
  <version>0.1.0</version>
  <description>The graph's reliability harness: fault injection (kills, signals, a frozen node, the soak run), strangers on a run's domain, and the independent bag checks of their outcome. The product never imports it.</description>
  <maintainer email="maintainers@quad-mrac.invalid">quad-mrac maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>quad_msgs_py</exec_depend>
  <exec_depend>quad_lockstep</exec_depend>
  <exec_depend>quad_bag</exec_depend>
  <exec_depend>quad_run</exec_depend>
  <exec_depend>quad_launcher</exec_depend>
  <!-- rosdep keys ending in -pip: ros2_ws/rosdep.yaml (rosdistro has none for Ubuntu 24.04) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

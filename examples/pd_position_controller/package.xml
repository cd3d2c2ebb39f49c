<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pd_position_controller</name>
  <version>0.1.0</version>
  <description>Example: a team's own PD position controller in the quad-mrac lockstep (scripts/launch.py --external position_controller).</description>
  <maintainer email="maintainers@quad-mrac.invalid">quad-mrac maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>quad_msgs_py</exec_depend>
  <exec_depend>quad_lockstep</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

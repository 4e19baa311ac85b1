<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kachaka_lidar_control</name>
  <version>0.1.0</version>
  <description>A checked LiDAR safety supervisor for the Kachaka robot: the reference three-sector
    policy as a state machine with a scan watchdog, a casadi velocity filter with a proven fallback,
    pluggable planners and a built-in 2D simulator.</description>
  <maintainer email="team@kachaka-lidar-control.invalid">kachaka_lidar_control team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

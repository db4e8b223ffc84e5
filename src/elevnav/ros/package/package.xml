<?xml version="1.0"?>
<package format="2">
  <name>elevnav</name>
  <version>0.1.0</version>
  <description>elevnav's ROS 1 node: a robot that enters a crowded elevator, with a clear-path voice.
    Not built by catkin: put this folder on ROS_PACKAGE_PATH (`elevnav ros --package-path`
    prints it) and roslaunch finds the launch file and the node.</description>
  <maintainer email="elevnav@example.org">elevnav</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
</package>

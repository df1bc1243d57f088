<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grasp_nodes</name>
  <version>0.1.0</version>
  <description>Task-level grasp planning for a three-fingered hand on a Puma 560 (Pollard, MIT AI-TR 1989):
    stable fingertip contacts, wrist feasibility, approach and global arm path, as a ROS 2 node graph
    with plans recorded to MCAP bags. Its interfaces are the grasp_msgs package in msgs/.</description>
  <maintainer email="grasp-nodes@example.com">grasp_nodes developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <depend>grasp_msgs</depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- from PyPI: python-fcl, yourdfpy, trimesh, manifold3d, mcap, mcap-ros2-support (pyproject.toml pins them) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

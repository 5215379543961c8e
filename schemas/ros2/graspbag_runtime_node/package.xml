<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>graspbag_runtime_node</name>
  <version>0.1.0</version>
  <description>
    graspbag's reference node: runs a learned grasp policy (graspbag_runtime, the Python module
    of graspbag's runtime) on a tactile hand, taking the contact estimator's settled probes,
    commanding fingertip displacements and publishing the recording protocol's topics, so that
    a ros2 bag record of them is a recording graspbag ingest reads.
  </description>
  <maintainer email="graspbag@example.com">graspbag maintainers</maintainer>
  <license>MIT</license>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>graspbag_msgs</exec_depend>
  <!-- graspbag_runtime: pip install the wheel of graspbag's bindings/python (README.md) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

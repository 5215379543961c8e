<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>graspbag_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages of graspbag's recording protocol: tactile probes (one Contact per finger),
    grasp controller activation and convergence events, and trial start/end events with the
    object description and the final grasp's friction coefficient mu0.
  </description>
  <maintainer email="graspbag@example.com">graspbag maintainers</maintainer>
  <license>MIT</license>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <build_depend>rosidl_default_generators</build_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>

  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>

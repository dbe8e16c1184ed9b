<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hrp2_description</name>
  <version>0.1.0</version>
  <description>HRP-2-like robot model from published figures: URDF, Pinocchio and MuJoCo loaders.</description>
  <maintainer email="maintainers@hrp2-wholebody.org">HRP-2 whole-body maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

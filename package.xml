<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flexlink_control</name>
  <version>0.1.0</version>
  <description>
    Functional-observer based sliding mode control (FO-SMC) of a single-link flexible
    manipulator: a verified numerical core, a 1 kHz controller node (fo_smc), a plant
    simulator node (plant_sim), and the flexlink command line tool.
  </description>
  <maintainer email="dev@flexlink.invalid">flexlink_control developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every package the installed modules import (test/project/test_dependencies.py checks it).
       rosbags (flexlink record / report) and python-control (control, the design's system norms)
       nfoursid (identification), dask and distributed (cluster studies) have no rosdep keys:
       pip install -c constraints.txt rosbags control nfoursid dask distributed (README). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pandas</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

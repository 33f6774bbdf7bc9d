<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pedsem_ros</name>
  <version>0.1.0</version>
  <description>
    Semantic mapping of the urban road environment from pedestrian activity observed by an
    autonomous vehicle: LIDAR/camera pedestrian detection and tracking, global-frame track
    aggregation, Gaussian-process activity learning and Bayesian/MRF inference of pedestrian
    path, entrance/exit, crossing and sidewalk layers.
  </description>
  <maintainer email="pedsem-dev@example.org">pedsem_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rosidl_parser</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-pyproj</exec_depend>
  <exec_depend>python3-osmium</exec_depend>  <!-- pyosmium (Debian python3-pyosmium) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-ruff-pip</test_depend>
  <test_depend>python3-mypy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>robust_control_ros</name>
  <version>0.1.0</version>
  <description>Robust controllers from the control literature (boom barrier, PMSM high-order sliding modes,
    RA-PKM, passivity-based visual servoing) in closed loop over ROS 2 topics, against plant
    simulators or CAN drives.</description>
  <maintainer email="maintainers@robust-control-ros.org">robust_control_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-cryptography</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <!-- No rosdep key for the rest of requirements.txt: casadi (IPOPT), cvxpy and clarabel (the LMI designs),
       control, mpmath, numba, canopen, cantools, rosbags, dask/distributed and pyarrow (campaigns),
       foxglove-sdk and websockets (the live view).  The package runs with the versions requirements.txt
       pins (numba 0.68, cvxpy 1.9, canopen 2.4, rosbags 0.11, ...), which are not what the distributions' keys
       install, and casadi, clarabel and rosbags have no Debian package at all.  On a ROS install run
       `grep -v '^ros-' requirements.txt | python3 -m pip install -r /dev/stdin` after rosdep (the ros-* lines are
       the PyPI wheels of a pip-only machine; README, "With a full ROS 2 install"). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

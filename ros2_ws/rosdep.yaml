# rosdep keys for the Python packages quad-mrac needs that rosdistro does not resolve on Ubuntu 24.04
# (ROS 2 Jazzy): rosdistro's rosdep/python.yaml has no mcap, mcap-ros2-support, zstandard, foxglove-sdk, rosbags, ray, pyarrow
# or optuna key, and its python3-numba resolves on Debian and Ubuntu 18.04/20.04 only. Each installs the PyPI
# package pinned in requirements.txt. Register this file once (docs/ros_package.md):
#   echo "yaml file://$PWD/ros2_ws/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-quad-mrac.list
#   rosdep update && rosdep install --from-paths ros2_ws/src --ignore-src -y
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-zstandard-pip:
  debian:
    pip:
      packages: [zstandard]
  ubuntu:
    pip:
      packages: [zstandard]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-ray-pip:
  debian:
    pip:
      packages: [ray]
  ubuntu:
    pip:
      packages: [ray]
python3-pyarrow-pip:
  debian:
    pip:
      packages: [pyarrow]
  ubuntu:
    pip:
      packages: [pyarrow]
python3-optuna-pip:
  debian:
    pip:
      packages: [optuna]
  ubuntu:
    pip:
      packages: [optuna]

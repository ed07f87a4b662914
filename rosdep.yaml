# rosdep rules for the dependencies that have no key in the public rosdistro index (pip only).
# Use: echo "yaml file://$PWD/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-cable-vernier.list
#      rosdep update
# Version ranges are in package.xml (version_gte/version_lt) and setup.py: rosdep's pip
# installer cannot check a specifier in a package name (ros-infrastructure/rosdep#873).
python3-cantools:
  ubuntu:
    pip:
      packages: [cantools]
  debian:
    pip:
      packages: [cantools]
python3-rosbags:
  ubuntu:
    pip:
      packages: [rosbags]
  debian:
    pip:
      packages: [rosbags]
python3-mcap:
  ubuntu:
    pip:
      packages: [mcap]
  debian:
    pip:
      packages: [mcap]
python3-mcap-ros2-support:
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
  debian:
    pip:
      packages: [mcap-ros2-support]
python3-canopen:
  ubuntu:
    pip:
      packages: [canopen]
  debian:
    pip:
      packages: [canopen]

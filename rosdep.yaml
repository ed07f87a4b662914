# rosdep rules for the dependencies that have no key in the public rosdistro index (pip only).
# Use: echo "yaml file://$PWD/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-cable-vernier.list
#      rosdep update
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

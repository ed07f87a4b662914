"""ROS 2 adapters. Importing this package confines DDS discovery to this host first."""
from cable_vernier.netns import confine_discovery

confine_discovery()

"""graspbag's reference ROS 2 node: the runtime's trial loop on a hand (README.md)."""

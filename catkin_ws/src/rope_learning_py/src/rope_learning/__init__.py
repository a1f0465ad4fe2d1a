"""rope_learning: the learned parts of the rope stack (torch), importable without a ROS master."""

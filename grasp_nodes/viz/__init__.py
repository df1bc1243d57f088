"""Pictures (layer: presentation; matplotlib, no ROS)."""

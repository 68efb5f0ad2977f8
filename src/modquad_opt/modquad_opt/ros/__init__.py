"""The planner's ROS boundary: message conversions, planner_node and the service client."""

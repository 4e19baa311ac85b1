"""Reading and writing recorded data (CARMEN logs, ROS 2 bags); pure Python, no rclpy."""

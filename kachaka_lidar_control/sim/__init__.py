"""A 2D simulator of the Kachaka: worlds, LiDAR model, kinematics, collision checks, episodes."""

"""auv_core: the ROS-free maths of auv-mpc (models, hazard, planner, tracker, scenes).

Nothing here imports rclpy; time always comes in as an argument, never from a clock.
"""

__version__ = "0.1.0"

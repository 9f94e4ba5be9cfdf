# Read by colcon through COLCON_DEFAULTS_FILE (scripts/ros_env.sh sets it): plain `colcon build`
# in this repository finds exactly the five packages and never crawls .venv.
build:
  base-paths: [src, auv_msgs_py, auv_sim, auv_planner, auv_tracker]
  symlink-install: true
test:
  base-paths: [src, auv_msgs_py, auv_sim, auv_planner, auv_tracker]
list:
  base-paths: [src, auv_msgs_py, auv_sim, auv_planner, auv_tracker]

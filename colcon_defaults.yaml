# Read by colcon through COLCON_DEFAULTS_FILE (scripts/ros_env.sh sets it): plain `colcon build`
# in this repository finds exactly the five packages and the tf2_msgs interface package (interfaces/,
# skipped by the Makefile when a tf2_msgs is installed) and never crawls .venv.
build:
  base-paths: [src, auv_msgs_py, auv_sim, auv_planner, auv_tracker, interfaces]
  symlink-install: true
test:
  base-paths: [src, auv_msgs_py, auv_sim, auv_planner, auv_tracker, interfaces]
list:
  base-paths: [src, auv_msgs_py, auv_sim, auv_planner, auv_tracker, interfaces]

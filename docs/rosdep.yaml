# rosdep keys auv-mpc needs that rosdistro does not (yet) define. Add this file as a rosdep source:
#   echo "yaml file://$PWD/docs/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-auv-mpc.list
#   rosdep update && rosdep install --from-paths . --ignore-src -y
# The versions are pinned in requirements/requirements.txt (test/test_packaging.py checks both agree).
python3-casadi:
  ubuntu:
    pip:
      packages: [casadi]
  debian:
    pip:
      packages: [casadi]
python3-rosbags:
  ubuntu:
    pip:
      packages: [rosbags]
  debian:
    pip:
      packages: [rosbags]

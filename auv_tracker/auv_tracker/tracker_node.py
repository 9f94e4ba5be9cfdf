"""Placeholder lmpc_tracker node: joins the ROS graph and spins until stopped."""

from auv_msgs_py.node_runtime import spin_until_shutdown


def main(args=None):
    spin_until_shutdown("lmpc_tracker", args)


if __name__ == "__main__":
    main()

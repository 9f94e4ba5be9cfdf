"""Process plumbing shared by every node executable: init, spin, clean shutdown on SIGINT/SIGTERM."""

from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def run_node(make_node, args=None) -> int:
    """Create the node with ``make_node()`` and spin it until Ctrl-C / SIGTERM; return exit status.

    A ``ValueError`` raised while the node is built (a bad parameter or scene file) is printed as
    one line naming the field and exits with status 2, before anything moves.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as err:
        print(f"[fatal] {err}", flush=True)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def spin_until_shutdown(name: str, args=None) -> int:
    """Spin a bare node called ``name`` (used by executables whose logic is not in yet)."""
    return run_node(lambda: Node(name), args)

"""Topic names, frame ids and QoS profiles of the suite: the one place they are defined.

Names are relative, so a namespace (``--ros-args -r __ns:=/auv1``) or a remap
(``-r odom:=/nav/odometry``) plugs the nodes into an existing stack.
"""

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

ODOM = "odom"  # nav_msgs/Odometry: vehicle state, twist in the body frame (REP-105)
OBSTACLES = "obstacles"  # visualization_msgs/MarkerArray: circles + velocity arrows
SONAR = "sonar"  # sensor_msgs/LaserScan: the simulated sonar, body frame (docs/SENSING.md)
OBSTACLES_ESTIMATED = "obstacles_estimated"  # MarkerArray: what a sonar planner believes (tracks)
PLAN = "plan"  # nav_msgs/Path: published by the planner only when it re-solves
WRENCH = "cmd_wrench"  # geometry_msgs/WrenchStamped: body-frame thrust command
THRUST_CMD = "thrust_cmd"  # std_msgs/Float64MultiArray: per-thruster forces [N] (conversions.thrust_to_msg)
PLANNER_STEP = "planner_step"  # std_msgs/Header: the planner finished step `stamp` (lock-step sync)
GOAL = "goal_pose"  # geometry_msgs/PoseStamped: planner goal (Nav2's name)
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray (absolute, the ROS convention)
CLOCK = "/clock"  # rosgraph_msgs/Clock from the simulator
TF = "/tf"  # tf2_msgs/TFMessage: world_frame -> body_frame (absolute, as tf2 listens)

WORLD_FRAME = "map"  # ENU, REP-103
BODY_FRAME = "base_link"  # FLU, REP-103

OBSTACLE_NS = "obstacles"  # CYLINDER markers, id = obstacle id
VELOCITY_NS = "obstacle_velocities"  # ARROW markers, same id, points = [c, c + w * 1 s]

#: Control topics with one legitimate producer each: a node reports a second publisher on them, and
#: with ``single_source`` reads only the first (auv_msgs_py.inbox).
SINGLE_SOURCE_TOPICS = (ODOM, PLAN, OBSTACLES, WRENCH, THRUST_CMD, PLANNER_STEP, CLOCK, SONAR,
                        OBSTACLES_ESTIMATED)

#: Sensor data, which drivers publish best effort (SensorDataQoS: DVL, USBL, localisation filters):
#: read by a reliable and a best-effort reader alike, each message once (auv_msgs_py.inbox).
SENSOR_TOPICS = (ODOM,)


def _reliable(depth: int, latched: bool) -> QoSProfile:
    """Reliable, keep-last ``depth``; transient-local when ``latched``, else volatile."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


#: Control-loop data (odom, obstacles, cmd_wrench, thrust_cmd): every message matters in lock-step, so
#: reliable and a short queue.
CONTROL_QOS = _reliable(10, latched=False)

#: Latched data (the current plan, the goal) is *published* transient-local, so a late subscriber
#: that asks for it (a recorder, RViz, a lock-step tracker) still gets the last one. Subscriptions
#: that must accept any producer use CONTROL_QOS: a volatile reader matches both volatile and
#: transient-local writers (Nav2, RViz's goal tool: reliable, volatile).
LATCHED_QOS = _reliable(1, latched=True)

#: planner_step notes: a tracker whose reader matches late (start-up) still gets the recent notes,
#: so no step of a lock-step run waits on a note lost to discovery.
STEP_QOS = _reliable(10, latched=True)

#: /tf as tf2's TransformBroadcaster publishes it (reliable, volatile, keep last 100).
TF_QOS = _reliable(100, latched=False)

#: /diagnostics as diagnostic_updater publishes it.
DIAGNOSTICS_QOS = _reliable(10, latched=False)

# Readers (auv_msgs_py.inbox.Inbox) keep more than writers: a flood from another publisher shares the
# reader's history with the real source, and a real message must not be pushed out of it before the
# input thread has taken it (it takes a few thousand messages per second). Writer and reader depths
# are independent in DDS, so these match the writers above.
INPUT_DEPTH = 100

#: Subscriptions to control data (odom, obstacles, cmd_wrench, goal_pose, plan from any producer).
INPUT_QOS = _reliable(INPUT_DEPTH, latched=False)

#: The lock-step tracker's plan reader (transient-local: a plan sent before it matched still arrives).
LATCHED_INPUT_QOS = _reliable(INPUT_DEPTH, latched=True)

#: planner_step notes, read transient-local (see STEP_QOS).
STEP_INPUT_QOS = _reliable(INPUT_DEPTH, latched=True)

#: /clock as the nodes' stamp window reads it: best effort matches any /clock writer (as rclpy's own
#: time source subscribes); as deep as the other inputs, or a /clock flood would push the real source's
#: ticks out before they are taken, the window would fall behind and real odometry look "in the future".
CLOCK_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=INPUT_DEPTH,
                             reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)


"""One simulated controller per arm of a cell, from its configuration alone (launch/sim_controllers.launch).

roslaunch cannot loop over a file's arms, so this node reads the configuration and starts, through roslaunch's own
API, one `sim_controller` node per arm in its namespace, named `<arm>_controller_sim`, each with `~arm`, `~config`
and `~rate`: the nodes a hand-written launch file would list. They are ordinary nodes (`rosnode kill` and
`rosparam set` reach them by name). When one dies and `~required` is true, this node stops the others and exits
with an error, so a launch that marks it required ends; stopped (SIGINT), it stops them too."""

import signal
import sys
from xml.sax.saxutils import quoteattr

from .cell_config import CellConfigError, load


def controller_name(arm):
    return f"{arm}_controller_sim"


def launch_xml(config_path, arms, namespace, rate, required):
    """The launch file text that starts one sim_controller per arm in `namespace`."""
    nodes = []
    for arm in arms:
        nodes.append(
            f'  <node pkg="multi_arm_planner" type="sim_controller" name={quoteattr(controller_name(arm))} '
            f'ns={quoteattr(namespace)} output="screen" required={quoteattr(str(bool(required)).lower())}>\n'
            f'    <param name="arm" value={quoteattr(arm)}/>\n'
            f'    <param name="config" value={quoteattr(config_path)}/>\n'
            f'    <param name="rate" value="{float(rate)!r}"/>\n'
            f'  </node>')
    return "<launch>\n" + "\n".join(nodes) + "\n</launch>\n"


def main():
    import rospy
    import roslaunch.parent
    import roslaunch.rlutil

    # roslaunch's process monitor takes SIGINT and SIGTERM: it stops the controllers, then this node.
    rospy.init_node("sim_controllers", disable_signals=True)
    config_path = rospy.get_param("~config", "")
    try:
        config, _ = load(config_path or None)
    except CellConfigError as e:
        sys.exit(f"sim_controllers: cell configuration {config_path!r}: {e}")
    arms = [a["name"] for a in config["arms"]]
    rate = float(rospy.get_param("~rate", 125.0))
    required = bool(rospy.get_param("~required", True))
    xml = launch_xml(config_path, arms, rospy.get_namespace(), rate, required)
    parent = roslaunch.parent.ROSLaunchParent(roslaunch.rlutil.get_or_generate_uuid(None, True), [],
                                              roslaunch_strs=[xml], show_summary=False)
    rospy.loginfo(f"sim_controllers: starting {', '.join(controller_name(a) for a in arms)} in "
                  f"{rospy.get_namespace()}")
    parent.start()
    stopped = []  # the signal that stopped this node, if one did (roslaunch's handler, installed by start, runs too)
    for sig in (signal.SIGINT, signal.SIGTERM):
        def on_signal(number, frame, chained=signal.getsignal(sig)):
            stopped.append(number)
            chained(number, frame)
        signal.signal(sig, on_signal)
    try:
        parent.spin()  # until every controller has ended, or a required one died (then the rest are stopped)
    finally:
        parent.shutdown()
    if required and not stopped:
        sys.exit("sim_controllers: a controller ended; the others were stopped")

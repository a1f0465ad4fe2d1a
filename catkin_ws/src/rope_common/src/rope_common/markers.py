"""rviz markers for a rope state: the polyline through its 65 points and a sphere per point."""

from __future__ import annotations

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from rope_msgs.msg import RopeState


def rope_state_markers(
    msg: RopeState,
    namespace: str,
    color: tuple[float, float, float, float] = (0.1, 0.4, 1.0, 1.0),
    width_m: float = 0.01,
) -> MarkerArray:
    """A LINE_STRIP through the points and a SPHERE_LIST of them, both in the state's frame.

    ``namespace`` separates ropes drawn by different nodes (``estimate``, ``goal``, ...);
    ``color`` is RGBA in [0, 1]; ``width_m`` is the line width and sphere diameter in metres.
    The state is assumed validated (see ``rope_common.conversions.validate_rope_state``).
    """
    points = [Point(p.x, p.y, p.z) for p in msg.points]
    markers = MarkerArray()
    for marker_id, kind in enumerate((Marker.LINE_STRIP, Marker.SPHERE_LIST)):
        marker = Marker()
        marker.header = msg.header
        marker.ns = namespace
        marker.id = marker_id
        marker.type = kind
        marker.action = Marker.ADD
        marker.pose.orientation.w = 1.0
        marker.scale.x = width_m
        if kind == Marker.SPHERE_LIST:
            marker.scale.x = marker.scale.y = marker.scale.z = 1.5 * width_m
        marker.color = ColorRGBA(*color)
        marker.points = points
        markers.markers.append(marker)
    return markers

// rviz markers for a rope state: the polyline through its 65 points (the C++ twin of
// rope_common.markers in Python).
#pragma once

#include <string>

#include <rope_msgs/RopeState.h>
#include <visualization_msgs/MarkerArray.h>

namespace rope_common {

/// A LINE_STRIP through the state's points, in its frame. @param width_m line width, metres;
/// r, g, b in [0, 1].
visualization_msgs::MarkerArray ropeStateMarkers(const rope_msgs::RopeState& msg,
                                                 const std::string& ns, float r, float g, float b,
                                                 double width_m);

}  // namespace rope_common

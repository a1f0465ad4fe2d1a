#include "rope_common/rope_markers.h"

namespace rope_common {

visualization_msgs::MarkerArray ropeStateMarkers(const rope_msgs::RopeState& msg,
                                                 const std::string& ns, float r, float g, float b,
                                                 double width_m) {
  visualization_msgs::Marker line;
  line.header = msg.header;
  line.ns = ns;
  line.type = visualization_msgs::Marker::LINE_STRIP;
  line.action = visualization_msgs::Marker::ADD;
  line.pose.orientation.w = 1.0;
  line.scale.x = width_m;
  line.color.r = r;
  line.color.g = g;
  line.color.b = b;
  line.color.a = 1.0F;
  line.points = msg.points;
  visualization_msgs::MarkerArray markers;
  markers.markers.push_back(line);
  return markers;
}

}  // namespace rope_common

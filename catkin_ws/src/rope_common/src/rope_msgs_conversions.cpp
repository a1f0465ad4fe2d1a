#include "rope_common/rope_msgs_conversions.h"

#include <cmath>
#include <sstream>

namespace rope_common {
namespace {

template <typename... Parts>
[[noreturn]] void fail(const Parts&... parts) {
  std::ostringstream text;
  (text << ... << parts);
  throw MessageError(text.str());
}

void checkFinite(double value, const std::string& field) {
  if (!std::isfinite(value)) fail(field, " is ", value, ", expected a finite number");
}

void checkGraspNode(int node, const std::string& field) {
  if (node < 0 || node >= kNumRopePoints)
    fail(field, " is ", node, ", expected 0..", kNumRopePoints - 1);
}

void checkLength(std::size_t actual, std::size_t expected, const std::string& field,
                 const std::string& rule) {
  if (actual != expected) fail(field, " has ", actual, " values, expected ", rule, " = ", expected);
}

std::string frameWithoutSlash(const std::string& frame) {
  return !frame.empty() && frame.front() == '/' ? frame.substr(1) : frame;
}

}  // namespace

void validateRopeState(const rope_msgs::RopeState& msg, const std::string& field) {
  if (frameWithoutSlash(msg.header.frame_id) != kTableFrame)
    fail(field, ".header.frame_id is '", msg.header.frame_id, "', expected '", kTableFrame, "'");
  if (msg.points.size() != static_cast<std::size_t>(kNumRopePoints))
    fail(field, ".points has ", msg.points.size(), " points, expected ", kNumRopePoints);
  for (std::size_t i = 0; i < msg.points.size(); ++i) {
    const std::string point = field + ".points[" + std::to_string(i) + "]";
    checkFinite(msg.points[i].x, point + ".x");
    checkFinite(msg.points[i].y, point + ".y");
    checkFinite(msg.points[i].z, point + ".z");
  }
  if (!msg.confidence.empty() && msg.confidence.size() != msg.points.size())
    fail(field, ".confidence has ", msg.confidence.size(), " values, expected 0 or ",
         kNumRopePoints);
  for (std::size_t i = 0; i < msg.confidence.size(); ++i) {
    const float c = msg.confidence[i];
    if (!(c >= 0.0F && c <= 1.0F))
      fail(field, ".confidence[", i, "] is ", c, ", expected a value in [0, 1]");
  }
}

RopePoints ropeStateToEigen(const rope_msgs::RopeState& msg, const std::string& field) {
  validateRopeState(msg, field);
  RopePoints points;
  for (int i = 0; i < kNumRopePoints; ++i) points.row(i) << msg.points[i].x, msg.points[i].y;
  return points;
}

Eigen::VectorXd ropeStateConfidence(const rope_msgs::RopeState& msg, const std::string& field) {
  validateRopeState(msg, field);
  Eigen::VectorXd confidence(static_cast<Eigen::Index>(msg.confidence.size()));
  for (Eigen::Index i = 0; i < confidence.size(); ++i) confidence[i] = msg.confidence[i];
  return confidence;
}

rope_msgs::RopeState eigenToRopeState(const RopePoints& points, const ros::Time& stamp,
                                      const Eigen::VectorXd& confidence) {
  rope_msgs::RopeState msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = kTableFrame;
  msg.points.resize(kNumRopePoints);
  for (int i = 0; i < kNumRopePoints; ++i) {
    msg.points[i].x = points(i, 0);
    msg.points[i].y = points(i, 1);
    msg.points[i].z = 0.0;
  }
  msg.confidence.assign(confidence.data(), confidence.data() + confidence.size());
  validateRopeState(msg, "points");
  return msg;
}

RopeActionData ropeActionFromMsg(const rope_msgs::RopeAction& msg, const std::string& field) {
  checkGraspNode(msg.grasp_node, field + ".grasp_node");
  checkFinite(msg.displacement_x_m, field + ".displacement_x_m");
  checkFinite(msg.displacement_y_m, field + ".displacement_y_m");
  return {msg.grasp_node, Eigen::Vector2d(msg.displacement_x_m, msg.displacement_y_m)};
}

rope_msgs::RopeAction ropeActionToMsg(const RopeActionData& action) {
  rope_msgs::RopeAction msg;
  checkGraspNode(action.grasp_node, "action.grasp_node");
  msg.grasp_node = static_cast<std::int16_t>(action.grasp_node);
  msg.displacement_x_m = action.displacement_m.x();
  msg.displacement_y_m = action.displacement_m.y();
  ropeActionFromMsg(msg, "action");
  return msg;
}

std::vector<RopeActionData> actionPlanActions(const rope_msgs::ActionPlan& msg) {
  std::vector<RopeActionData> actions;
  actions.reserve(msg.actions.size());
  for (std::size_t i = 0; i < msg.actions.size(); ++i)
    actions.push_back(
        ropeActionFromMsg(msg.actions[i], "ActionPlan.actions[" + std::to_string(i) + "]"));
  if (!msg.predicted_states.empty() && msg.predicted_states.size() != msg.actions.size())
    fail("ActionPlan.predicted_states has ", msg.predicted_states.size(),
         " states, expected 0 or one per action (", msg.actions.size(), ")");
  for (std::size_t i = 0; i < msg.predicted_states.size(); ++i)
    validateRopeState(msg.predicted_states[i],
                      "ActionPlan.predicted_states[" + std::to_string(i) + "]");
  checkFinite(msg.predicted_cost, "ActionPlan.predicted_cost");
  return actions;
}

rope_msgs::Rollout::Request rolloutRequestToMsg(const RolloutBatch& batch) {
  const int k = batch.numSequences();
  const int t = batch.horizon();
  if (k <= 0 || t <= 0) fail("batch.grasp_nodes is ", k, " x ", t, ", expected at least 1 x 1");
  if (batch.displacements_m.rows() != static_cast<Eigen::Index>(k) * t)
    fail("batch.displacements_m has ", batch.displacements_m.rows(),
         " rows, expected num_sequences * horizon = ", static_cast<long>(k) * t);
  rope_msgs::Rollout::Request request;
  request.start = eigenToRopeState(batch.start, ros::Time(0));
  if (batch.goal) request.goal = eigenToRopeState(*batch.goal, ros::Time(0));
  request.num_sequences = static_cast<std::uint32_t>(k);
  request.horizon = static_cast<std::uint32_t>(t);
  request.grasp_nodes.resize(static_cast<std::size_t>(k) * t);
  request.displacements_m.resize(static_cast<std::size_t>(k) * t * 2);
  for (int s = 0; s < k; ++s) {
    for (int step = 0; step < t; ++step) {
      const std::size_t index = static_cast<std::size_t>(s) * t + step;
      request.grasp_nodes[index] = static_cast<std::int16_t>(batch.grasp_nodes(s, step));
      request.displacements_m[2 * index] = static_cast<float>(batch.displacements_m(index, 0));
      request.displacements_m[2 * index + 1] = static_cast<float>(batch.displacements_m(index, 1));
    }
  }
  request.return_states = batch.return_states;
  rolloutRequestFromMsg(request);  // the same checks a server applies
  return request;
}

RolloutBatch rolloutRequestFromMsg(const rope_msgs::Rollout::Request& request) {
  const std::size_t k = request.num_sequences;
  const std::size_t t = request.horizon;
  if (k == 0) fail("Rollout.num_sequences is 0, expected at least 1");
  if (t == 0) fail("Rollout.horizon is 0, expected at least 1");
  checkLength(request.grasp_nodes.size(), k * t, "Rollout.grasp_nodes", "num_sequences * horizon");
  checkLength(request.displacements_m.size(), k * t * 2, "Rollout.displacements_m",
              "num_sequences * horizon * 2");
  RolloutBatch batch;
  batch.start = ropeStateToEigen(request.start, "Rollout.start");
  if (!request.goal.points.empty()) batch.goal = ropeStateToEigen(request.goal, "Rollout.goal");
  batch.grasp_nodes.resize(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(t));
  batch.displacements_m.resize(static_cast<Eigen::Index>(k * t), 2);
  for (std::size_t i = 0; i < k * t; ++i) {
    checkGraspNode(request.grasp_nodes[i], "Rollout.grasp_nodes[" + std::to_string(i) + "]");
    batch.grasp_nodes(static_cast<Eigen::Index>(i / t), static_cast<Eigen::Index>(i % t)) =
        request.grasp_nodes[i];
    for (std::size_t c = 0; c < 2; ++c) {
      const double d = request.displacements_m[2 * i + c];
      checkFinite(d, "Rollout.displacements_m[" + std::to_string(2 * i + c) + "]");
      batch.displacements_m(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(c)) = d;
    }
  }
  batch.return_states = request.return_states;
  return batch;
}

RolloutResult rolloutResponseFromMsg(const rope_msgs::Rollout::Response& response,
                                     int num_sequences, int horizon, bool has_goal,
                                     bool with_states) {
  if (!response.success) fail("Rollout failed: ", response.message);
  const std::size_t k = static_cast<std::size_t>(num_sequences);
  const std::size_t t = static_cast<std::size_t>(horizon);
  checkLength(response.costs.size(), has_goal ? k : 0, "Rollout.costs",
              has_goal ? "num_sequences" : "0 without a goal");
  checkLength(response.predicted_states_m.size(), with_states ? k * t * kNumRopePoints * 2 : 0,
              "Rollout.predicted_states_m",
              with_states ? "num_sequences * horizon * 65 * 2" : "0 without return_states");
  RolloutResult result;
  result.costs.resize(static_cast<Eigen::Index>(response.costs.size()));
  for (std::size_t i = 0; i < response.costs.size(); ++i) {
    checkFinite(response.costs[i], "Rollout.costs[" + std::to_string(i) + "]");
    result.costs[static_cast<Eigen::Index>(i)] = response.costs[i];
  }
  const std::size_t per_state = kNumRopePoints * 2;
  for (std::size_t s = 0; s * per_state < response.predicted_states_m.size(); ++s) {
    RopePoints points;
    for (int i = 0; i < kNumRopePoints; ++i) {
      for (int c = 0; c < 2; ++c) {
        const std::size_t index = s * per_state + static_cast<std::size_t>(i) * 2 + c;
        checkFinite(response.predicted_states_m[index],
                    "Rollout.predicted_states_m[" + std::to_string(index) + "]");
        points(i, c) = response.predicted_states_m[index];
      }
    }
    result.states.push_back(points);
  }
  return result;
}

}  // namespace rope_common

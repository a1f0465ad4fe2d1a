#include "rope_mpc/service_rollout_model.h"

#include <optional>
#include <stdexcept>

#include "rope_common/rope_msgs_conversions.h"
#include "rope_common/service_call.h"
#include "rope_msgs/Rollout.h"

namespace rope_mpc {
namespace {

rope_common::RolloutResult call(ros::NodeHandle& nh, const std::string& service,
                                const rope_common::RopePoints& start,
                                const std::vector<int>& grasp_nodes,
                                const std::vector<Displacements>& sequences,
                                const std::optional<rope_common::RopePoints>& goal,
                                bool with_states, double timeout_s) {
  const int k = static_cast<int>(sequences.size());
  const int t = k > 0 ? static_cast<int>(sequences.front().rows()) : 0;
  rope_common::RolloutBatch batch;
  batch.start = start;
  batch.grasp_nodes.resize(k, t);
  batch.displacements_m.resize(static_cast<Eigen::Index>(k) * t, 2);
  for (int s = 0; s < k; ++s) {
    batch.grasp_nodes.row(s).setConstant(grasp_nodes[s]);
    batch.displacements_m.middleRows(static_cast<Eigen::Index>(s) * t, t) = sequences[s];
  }
  batch.goal = goal;
  batch.return_states = with_states;
  rope_msgs::Rollout srv;
  srv.request = rope_common::rolloutRequestToMsg(batch);
  const std::string problem = rope_common::callService(nh, service, srv, timeout_s);
  if (!problem.empty()) throw std::runtime_error(problem);
  return rope_common::rolloutResponseFromMsg(srv.response, k, t, goal.has_value(), with_states);
}

}  // namespace

ServiceRolloutModel::ServiceRolloutModel(ros::NodeHandle& nh, std::string service, double timeout_s)
    : nh_(nh), service_(std::move(service)), timeout_s_(timeout_s) {}

std::vector<double> ServiceRolloutModel::costs(const rope_common::RopePoints& start,
                                               const std::vector<int>& grasp_nodes,
                                               const std::vector<Displacements>& sequences,
                                               const rope_common::RopePoints& goal) {
  const rope_common::RolloutResult result =
      call(nh_, service_, start, grasp_nodes, sequences, goal, false, timeout_s_);
  return {result.costs.data(), result.costs.data() + result.costs.size()};
}

ServiceRolloutModel::States ServiceRolloutModel::states(const rope_common::RopePoints& start,
                                                        int grasp_node,
                                                        const Displacements& actions) {
  return call(nh_, service_, start, {grasp_node}, {actions}, std::nullopt, true, timeout_s_).states;
}

rope_msgs::ActionPlan toActionPlan(const Plan& plan, const ServiceRolloutModel::States& predicted,
                                   const ros::Time& stamp) {
  rope_msgs::ActionPlan msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = "table";
  for (int t = 0; t < plan.actions.rows(); ++t) {
    rope_common::RopeActionData action;
    action.grasp_node = plan.grasp_node;
    action.displacement_m = plan.actions.row(t).transpose();
    msg.actions.push_back(rope_common::ropeActionToMsg(action));
    msg.predicted_states.push_back(rope_common::eigenToRopeState(predicted[t], stamp));
  }
  msg.predicted_cost = static_cast<float>(plan.predicted_cost);
  return msg;
}

}  // namespace rope_mpc

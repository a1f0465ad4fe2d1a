// The learned dynamics as the planners see them on ROS: a RolloutModel over the
// /dynamics/rollout service (rope_msgs/Rollout), one request per call.
#pragma once

#include <string>
#include <vector>

#include <ros/node_handle.h>
#include <Eigen/StdVector>

#include "rope_mpc/mppi_planner.h"
#include "rope_msgs/ActionPlan.h"

namespace rope_mpc {

/// One request per call and a new connection each, so that a restarted server is found again
/// on the next call; a call waits at most `timeout_s` of wall time for the server (a hung one
/// would otherwise hold the planner for ever). Throws std::runtime_error (the service is not
/// there or did not answer in time) or
/// rope_common::MessageError (it refused, with its message, or answered the wrong lengths).
class ServiceRolloutModel : public RolloutModel {
 public:
  using States =
      std::vector<rope_common::RopePoints, Eigen::aligned_allocator<rope_common::RopePoints>>;

  ServiceRolloutModel(ros::NodeHandle& nh, std::string service, double timeout_s = 30.0);
  void setTimeout(double seconds) { timeout_s_ = seconds; }

  std::vector<double> costs(const rope_common::RopePoints& start,
                            const std::vector<int>& grasp_nodes,
                            const std::vector<Displacements>& sequences,
                            const rope_common::RopePoints& goal) override;

  /// The predicted state after each action of one sequence (for the plan and tracking).
  States states(const rope_common::RopePoints& start, int grasp_node, const Displacements& actions);

 private:
  ros::NodeHandle nh_;
  std::string service_;
  double timeout_s_;
};

/// The plan as mppi/plan publishes it: its actions and the states predicted after each, stamped
/// with the observation it was made from, frame `table`.
rope_msgs::ActionPlan toActionPlan(const Plan& plan, const ServiceRolloutModel::States& predicted,
                                   const ros::Time& stamp);

}  // namespace rope_mpc

// Conversions between rope_msgs messages and Eigen, with the validation every node applies to what
// it receives: 65 points, all finite, frame `table`, grasp nodes in 0..64, consistent array
// lengths. A malformed message throws MessageError whose text names the field and the value.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <rope_msgs/ActionPlan.h>
#include <rope_msgs/Rollout.h>
#include <rope_msgs/RopeAction.h>
#include <rope_msgs/RopeState.h>
#include <ros/time.h>
#include <Eigen/Core>

#include "rope_common/rope_state.h"

namespace rope_common {

/// Raised for a malformed message; what() names the field and the value.
class MessageError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// One action: grasp node `grasp_node` (0..64) and move it by `displacement_m` (metres, `table`).
struct RopeActionData {
  int grasp_node = 0;
  Eigen::Vector2d displacement_m = Eigen::Vector2d::Zero();
};

/// A batch of K action sequences of T steps from one start state (what Rollout.srv carries).
struct RolloutBatch {
  RopePoints start = RopePoints::Zero();
  /// K x T grasp node indices.
  Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> grasp_nodes;
  /// (K * T) x 2 displacements in metres, row k * T + t is action t of sequence k.
  Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor> displacements_m;
  std::optional<RopePoints> goal;
  bool return_states = false;

  int numSequences() const { return static_cast<int>(grasp_nodes.rows()); }
  int horizon() const { return static_cast<int>(grasp_nodes.cols()); }
};

/// What a Rollout answer carries: K costs and, when asked, K * T predicted states.
struct RolloutResult {
  Eigen::VectorXd costs;
  /// State after action t of sequence k at index k * T + t; empty unless states were asked for.
  std::vector<RopePoints, Eigen::aligned_allocator<RopePoints>> states;
};

/// Throws MessageError unless `msg` has 65 finite points in frame `table` and 0 or 65 confidences
/// in [0, 1]. @param field the name used in the message, e.g. "Rollout.goal".
void validateRopeState(const rope_msgs::RopeState& msg, const std::string& field = "RopeState");

/// Validates and returns the x, y of the 65 points (metres, `table`).
RopePoints ropeStateToEigen(const rope_msgs::RopeState& msg,
                            const std::string& field = "RopeState");

/// Validates and returns the per-point confidence: empty, or 65 values.
Eigen::VectorXd ropeStateConfidence(const rope_msgs::RopeState& msg,
                                    const std::string& field = "RopeState");

/// Builds a RopeState in frame `table` with z = 0. @param confidence empty or 65 values in [0, 1].
/// Throws MessageError for a non-finite point or a confidence of the wrong size or range.
rope_msgs::RopeState eigenToRopeState(const RopePoints& points, const ros::Time& stamp,
                                      const Eigen::VectorXd& confidence = Eigen::VectorXd());

/// Validates (node 0..64, finite displacement) and converts a RopeAction.
RopeActionData ropeActionFromMsg(const rope_msgs::RopeAction& msg,
                                 const std::string& field = "RopeAction");

/// Converts an action to its message, validating it the same way.
rope_msgs::RopeAction ropeActionToMsg(const RopeActionData& action);

/// Validates an ActionPlan (every action; predicted_states empty or one per action) and returns
/// its actions.
std::vector<RopeActionData> actionPlanActions(const rope_msgs::ActionPlan& msg);

/// Packs a batch into a Rollout request, validating shapes and values.
rope_msgs::Rollout::Request rolloutRequestToMsg(const RolloutBatch& batch);

/// Validates a Rollout request (lengths against num_sequences and horizon, nodes, finiteness,
/// start and optional goal) and unpacks it.
RolloutBatch rolloutRequestFromMsg(const rope_msgs::Rollout::Request& request);

/// Validates and unpacks a Rollout response to a request of K sequences of T steps. Throws
/// MessageError when success is false (with the server's message) or when lengths disagree.
RolloutResult rolloutResponseFromMsg(const rope_msgs::Rollout::Response& response,
                                     int num_sequences, int horizon, bool has_goal,
                                     bool with_states);

}  // namespace rope_common

// Tests of rope_mpc/action_executor.h: the waypoints of an action reached through forward
// kinematics, checked joint trajectories within Franka's limits over random actions, and each
// refusal with its cause.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "rope_mpc/action_executor.h"

namespace rope_mpc {
namespace {

using panda_model::JointVector;
using panda_model::PandaLimits;

panda_model::PandaKinematics cellKinematics() {
  // The simulated cell: the base 0.5 m behind the workspace centre, facing +x.
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translation() << -0.5, 0.0, 0.0;
  return panda_model::PandaKinematics(base);
}

Eigen::Vector3d tcpAt(const ActionExecutor& executor, const JointVector& q) {
  return executor.kinematics().tcpPoseInTable(q).translation();
}

TEST(ActionExecutor, StepsReachTheActionsWaypoints) {
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  const Eigen::Vector2d grasp(0.1, 0.15), displacement(0.02, -0.01);
  const ExecutionPlan plan = executor.plan(grasp, displacement, 0.3, PandaLimits::ready());
  std::vector<std::string> names;
  for (const auto& step : plan.steps) names.push_back(step.name);
  EXPECT_EQ(names, (std::vector<std::string>{"approach", "descend", "grasp", "carry", "release",
                                             "retreat", "clear"}));
  const ExecutorParams& p = executor.params();
  // FK of each move's last joint angles is the waypoint it was meant to reach (IK tolerance).
  const auto end_of = [&](const std::string& name) {
    for (const auto& step : plan.steps)
      if (step.name == name) return tcpAt(executor, step.trajectory.points().back().positions);
    ADD_FAILURE() << "no step " << name;
    return Eigen::Vector3d(Eigen::Vector3d::Zero());
  };
  EXPECT_LT((end_of("approach") - Eigen::Vector3d(0.1, 0.15, p.approach_height_m)).norm(), 1e-3);
  EXPECT_LT((end_of("descend") - Eigen::Vector3d(0.1, 0.15, p.grasp_height_m)).norm(), 1e-3);
  EXPECT_LT((end_of("carry") - Eigen::Vector3d(0.12, 0.14, p.grasp_height_m)).norm(), 1e-3);
  EXPECT_LT((end_of("retreat") - Eigen::Vector3d(0.12, 0.14, p.approach_height_m)).norm(), 1e-3);
  // Then clear of the camera's view: back where the TCP is in the ready pose.
  const Eigen::Vector3d rest = tcpAt(executor, PandaLimits::ready());
  EXPECT_LT((end_of("clear") - rest).norm(), 1e-3);
  EXPECT_LT((tcpAt(executor, plan.final_q) - end_of("clear")).norm(), 1e-9);
  // The carry lifts by lift_height_m and no higher.
  double highest = 0.0;
  for (const auto& step : plan.steps)
    if (step.name == "carry")
      for (const auto& s : step.cartesian) highest = std::max(highest, s.position_m.z());
  EXPECT_NEAR(highest, p.grasp_height_m + p.lift_height_m, 1e-9);
  // The gripper is turned to the requested yaw (or yaw + pi: a parallel gripper is symmetric)
  // for the carry, and back to the ready pose's yaw at the end.
  for (const auto& step : plan.steps)
    if (step.name == "carry")
      EXPECT_NEAR(
          std::remainder(executor.tcpYaw(step.trajectory.points().back().positions) - 0.3, M_PI),
          0.0, 1e-3);
  EXPECT_NEAR(std::remainder(executor.tcpYaw(plan.final_q) - executor.tcpYaw(PandaLimits::ready()),
                             2 * M_PI),
              0.0, 1e-3);
}

TEST(ActionExecutor, AnApproachFromRopeHeightGoesStraightUpFirst) {
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  const ExecutorParams& p = executor.params();
  // Joint angles with the TCP down at the rope, as after a grasp that found nothing.
  const JointVector low =
      executor.kinematics().inverseTopDownInTable(Eigen::Vector3d(0.0, 0.0, p.grasp_height_m), 0.0);
  const ExecutionPlan plan = executor.plan({0.1, 0.2}, {0.01, 0.0}, 0.0, low);
  const auto& approach = plan.steps.front().cartesian;
  const Eigen::Vector2d below = approach.front().position_m.head<2>();
  EXPECT_LT(below.norm(), 1e-5);
  for (const auto& s : approach) {
    if (s.position_m.z() < p.approach_height_m - 1e-6) {
      EXPECT_LT((s.position_m.head<2>() - below).norm(), 1e-9)
          << "moved sideways below approach height";
    }
  }
}

TEST(ActionExecutor, RandomActionsGiveCheckedTrajectoriesWithinTheLimits) {
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  const JointVector vmax = PandaLimits::velocityMax();
  const CartesianLimits& limits = executor.params().limits;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> x(-0.15, 0.35), y(-0.35, 0.35), yaw(-M_PI, M_PI);
  std::uniform_real_distribution<double> d(-0.03, 0.03);
  JointVector q = PandaLimits::ready();
  int planned = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::Vector2d grasp(x(rng), y(rng)), displacement(d(rng), d(rng));
    ExecutionPlan plan;
    try {
      plan = executor.plan(grasp, displacement, yaw(rng), q);
    } catch (const ExecutionError& error) {
      // A refusal must come with a cause other than bad input, and say which step.
      EXPECT_NE(error.cause, ExecutionError::Cause::kInput) << error.what();
      continue;
    }
    ++planned;
    JointVector from = q;
    for (const auto& step : plan.steps) {
      if (step.kind != ExecutionStep::Kind::kMove) continue;
      const auto& points = step.trajectory.points();
      ASSERT_TRUE(step.trajectory.check(from).ok())
          << step.name << ": " << step.trajectory.check(from).message;
      for (std::size_t i = 1; i < points.size(); ++i) {
        const double dt = points[i].time_from_start_s - points[i - 1].time_from_start_s;
        const JointVector implied = (points[i].positions - points[i - 1].positions) / dt;
        for (int j = 0; j < panda_model::kPandaJoints; ++j) {
          EXPECT_LE(std::abs(implied[j]), vmax[j]) << step.name << " point " << i << " joint " << j;
          EXPECT_LE(std::abs(points[i].velocities[j]), vmax[j]);
        }
      }
      for (const auto& s : step.cartesian) {
        EXPECT_LE(s.velocity_mps.norm(), limits.max_velocity_mps * (1 + 1e-6));
        EXPECT_LE(s.acceleration_mps2.norm(), limits.max_acceleration_mps2 * (1 + 1e-6));
        EXPECT_LE(std::abs(s.yaw_rate_radps), limits.max_angular_velocity_radps * (1 + 1e-6));
      }
      from = points.back().positions;
    }
    q = plan.final_q;  // the next action starts where this one ended
    // Each action ends with the hand turned back: joint 7 does not creep toward a limit.
    EXPECT_LT(std::abs(q[6] - PandaLimits::ready()[6]), M_PI / 2 + 0.3) << "action " << trial;
  }
  EXPECT_GE(planned, 35) << "most actions in the near half of the workspace are reachable";
}

TEST(ActionExecutor, AHandTurnedToJointSevensLimitStillPlansAndTurnsBack) {
  // Joint angles a trial once ended an action with (before the hand was turned back after each
  // action): joint 7 at -2.82 rad, 0.08 rad from its limit. From there no turn of the gripper is
  // reachable along a Cartesian path (joint 7 pinned at its limit, or the inverse kinematics
  // jumping branch); the executor unwinds to the ready pose first, for every yaw asked.
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  JointVector stuck;
  stuck << -0.29739, -0.80517, 0.19031, -2.35326, 0.13681, 1.55733, -2.81934;
  const double ready_j7 = PandaLimits::ready()[6];
  int planned = 0, total = 0, unwound = 0;
  for (double yaw = -M_PI; yaw < M_PI; yaw += 0.8) {
    for (const Eigen::Vector2d grasp : {Eigen::Vector2d(0.1, 0.15), Eigen::Vector2d(-0.1, -0.2)}) {
      ++total;
      try {
        const ExecutionPlan plan = executor.plan(grasp, {0.02, 0.0}, yaw, stuck);
        ++planned;
        // Every move checked from where the one before it ended.
        JointVector from = stuck;
        for (const auto& step : plan.steps) {
          if (step.kind != ExecutionStep::Kind::kMove) continue;
          ASSERT_TRUE(step.trajectory.check(from).ok())
              << step.name << ": " << step.trajectory.check(from).message;
          from = step.trajectory.points().back().positions;
        }
        if (plan.steps.front().name == "unwind") ++unwound;
        // The clear move turned the hand back toward the ready pose's turn.
        EXPECT_LT(std::abs(plan.final_q[6] - ready_j7), M_PI / 2 + 0.3) << "yaw " << yaw;
      } catch (const ExecutionError& error) {
        ADD_FAILURE() << "yaw " << yaw << ": " << error.what();
      }
    }
  }
  EXPECT_EQ(planned, total);
  EXPECT_GT(unwound, 0) << "no action needed the unwinding: the case no longer tests it";
  // From the ready pose itself there is nothing to unwind.
  const ExecutionPlan plan = executor.plan({0.1, 0.15}, {0.02, 0.0}, 0.3, PandaLimits::ready());
  EXPECT_EQ(plan.steps.front().name, "approach");
}

TEST(ActionExecutor, AnArmLeftLowNearTheBaseRetreatsUnwindsAndPlans) {
  // Where a stopped action can leave the arm: down at the rope, 2 cm above the table, folded
  // close to the base (joint 4 near its limit; found by a search over random low poses). From
  // there the Cartesian approach to these grasp points leaves the joint limits or jumps branch.
  // Below approach height a joint-space unwind alone would sweep the rope: the plan goes
  // straight up first, then unwinds to the ready pose, then acts.
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  const ExecutorParams& p = executor.params();
  JointVector first, second;
  first << 0.27982, 0.39554, -0.04321, -2.56285, 0.09096, 2.95731, -1.50708;
  second << 0.65218, 0.25982, -0.03654, -2.91955, -0.24456, 3.18036, 0.77875;
  const std::vector<std::pair<JointVector, Eigen::Vector2d>> cases{{first, {-0.274, 0.162}},
                                                                   {second, {-0.245, -0.2}}};
  // Each action plans from there exactly when it plans from the ready pose (points this close
  // to the base are reachable in some yaws only).
  int from_ready = 0, from_low = 0, recovered = 0;
  for (const auto& [low, grasp] : cases) {
    const Eigen::Vector3d start = tcpAt(executor, low);
    ASSERT_LT(start.z(), p.approach_height_m - 0.05);
    for (double yaw = -M_PI; yaw < M_PI; yaw += 0.4) {
      bool ready_ok = true;
      try {
        executor.plan(grasp, {0.02, 0.0}, yaw, PandaLimits::ready());
        ++from_ready;
      } catch (const ExecutionError&) {
        ready_ok = false;
      }
      try {
        const ExecutionPlan plan = executor.plan(grasp, {0.02, 0.0}, yaw, low);
        ++from_low;
        EXPECT_TRUE(ready_ok) << "yaw " << yaw << " plans from the low pose only";
        const bool up_first = plan.steps.size() > 2 && plan.steps[0].name == "retreat" &&
                              plan.steps[1].name == "unwind";
        if (up_first) ++recovered;
        JointVector from = low;
        for (std::size_t i = 0; i < plan.steps.size(); ++i) {
          const ExecutionStep& step = plan.steps[i];
          if (step.kind != ExecutionStep::Kind::kMove) continue;
          ASSERT_TRUE(step.trajectory.check(from).ok())
              << step.name << ": " << step.trajectory.check(from).message;
          for (const auto& s : step.cartesian) {
            if (up_first && i == 0) {
              EXPECT_LT((s.position_m.head<2>() - start.head<2>()).norm(), 2e-3)
                  << "sideways at rope height";
            }
            if (step.name == "unwind") EXPECT_GE(s.position_m.z(), p.approach_height_m - 1e-3);
          }
          from = step.trajectory.points().back().positions;
        }
      } catch (const ExecutionError& error) {
        EXPECT_FALSE(ready_ok) << "yaw " << yaw
                               << " plans from the ready pose only: " << error.what();
      }
    }
  }
  EXPECT_GT(from_ready, 0) << "no yaw reaches the grasp points: the case tests nothing";
  EXPECT_EQ(from_low, from_ready);
  EXPECT_GT(recovered, 0) << "no action needed the retreat and unwind: the case no longer tests it";
}

TEST(ActionExecutor, ClearOutTakesTheArmUpAndBackToTheReadyPose) {
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  const ExecutorParams& p = executor.params();
  const Eigen::Vector3d rest = tcpAt(executor, PandaLimits::ready());
  // Down at the rope, as after a grasp that found nothing: up first, then clear.
  const JointVector low = executor.kinematics().inverseTopDownInTable(
      Eigen::Vector3d(0.1, -0.1, p.grasp_height_m), 0.7);
  const ExecutionPlan plan = executor.clearOut(low);
  ASSERT_EQ(plan.steps.size(), 2u);
  EXPECT_EQ(plan.steps[0].name, "retreat");
  EXPECT_EQ(plan.steps[1].name, "clear");
  for (const auto& s : plan.steps[0].cartesian)
    EXPECT_LT((s.position_m.head<2>() - Eigen::Vector2d(0.1, -0.1)).norm(), 1e-6)
        << "sideways at rope height";
  JointVector from = low;
  for (const auto& step : plan.steps) {
    ASSERT_TRUE(step.trajectory.check(from).ok())
        << step.name << ": " << step.trajectory.check(from).message;
    from = step.trajectory.points().back().positions;
  }
  EXPECT_LT((tcpAt(executor, plan.final_q) - rest).norm(), 1e-3);
  EXPECT_NEAR(std::remainder(executor.tcpYaw(plan.final_q) - executor.tcpYaw(PandaLimits::ready()),
                             2 * M_PI),
              0.0, 1e-3);
  // Wound to joint 7's limit up high: unwound in joint space instead.
  JointVector stuck;
  stuck << -0.29739, -0.80517, 0.19031, -2.35326, 0.13681, 1.55733, -2.81934;
  const ExecutionPlan unwound = executor.clearOut(stuck);
  ASSERT_FALSE(unwound.steps.empty());
  EXPECT_LT((tcpAt(executor, unwound.final_q) - rest).norm(), 1e-3);
  EXPECT_LT(std::abs(unwound.final_q[6] - PandaLimits::ready()[6]), M_PI / 2);
}

TEST(ActionExecutor, TooFastLimitsAreSlowedToTheJointVelocityLimits) {
  ExecutorParams params;
  params.limits.max_velocity_mps = 20.0;  // far beyond what the joints allow
  params.limits.max_acceleration_mps2 = 200.0;
  params.limits.max_jerk_mps3 = 1e5;
  params.max_retimes = 6;
  const ActionExecutor executor(cellKinematics(), params);
  const ExecutionPlan plan = executor.plan({0.1, -0.25}, {0.0, 0.03}, 0.0, PandaLimits::ready());
  const JointVector vmax = PandaLimits::velocityMax();
  const auto& approach = plan.steps.front();
  ASSERT_EQ(approach.name, "approach");
  double peak_ratio = 0.0;
  for (const auto& point : approach.trajectory.points())
    peak_ratio = std::max(peak_ratio, Eigen::Map<const JointVector>(point.velocities.data())
                                          .cwiseAbs()
                                          .cwiseQuotient(vmax)
                                          .maxCoeff());
  EXPECT_LE(peak_ratio, 1.0);
  EXPECT_GT(peak_ratio, 0.3) << "slowed by about the overshoot, not to a crawl";

  params.max_retimes = 0;
  const ActionExecutor strict(cellKinematics(), params);
  try {
    strict.plan({0.1, -0.25}, {0.0, 0.03}, 0.0, PandaLimits::ready());
    FAIL() << "expected a velocity-limit refusal";
  } catch (const ExecutionError& error) {
    EXPECT_EQ(error.cause, ExecutionError::Cause::kTrajectoryCheck);
    EXPECT_EQ(error.code, static_cast<int>(panda_model::TrajectoryError::kVelocityLimit));
    EXPECT_NE(std::string(error.what()).find("approach"), std::string::npos) << error.what();
  }
}

TEST(ActionExecutor, UnreachableAndBadInputAreRefusedWithTheReason) {
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  EXPECT_TRUE(executor.reachable({0.1, 0.0}));
  EXPECT_FALSE(executor.reachable({1.5, 0.0}));   // 2 m from the base
  EXPECT_FALSE(executor.reachable({-0.5, 0.0}));  // on the base itself
  try {
    executor.plan({1.5, 0.0}, {0.01, 0.0}, 0.0, PandaLimits::ready());
    FAIL() << "expected an IK refusal";
  } catch (const ExecutionError& error) {
    EXPECT_EQ(error.cause, ExecutionError::Cause::kInverseKinematics);
    EXPECT_NE(std::string(error.what()).find("approach"), std::string::npos) << error.what();
  }
  try {
    executor.plan({0.1, NAN}, {0.01, 0.0}, 0.0, PandaLimits::ready());
    FAIL() << "expected an input refusal";
  } catch (const ExecutionError& error) {
    EXPECT_EQ(error.cause, ExecutionError::Cause::kInput);
    EXPECT_NE(std::string(error.what()).find("grasp point"), std::string::npos) << error.what();
  }
  ExecutorParams bad;
  bad.grasp_height_m = 0.2;
  EXPECT_THROW(ActionExecutor(cellKinematics(), bad), std::invalid_argument);
  bad = ExecutorParams{};
  bad.carry_speed_fraction = 0.0;
  EXPECT_THROW(ActionExecutor(cellKinematics(), bad), std::invalid_argument);
}

TEST(ExecutedPath, LaysTheMovesFromDescentToRetreatOnTheClockWithTheGripperTimes) {
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  const ExecutionPlan plan = executor.plan(Eigen::Vector2d(0.1, 0.15), Eigen::Vector2d(0.02, -0.01),
                                           0.3, PandaLimits::ready());
  // Each step sent 0.25 s after the previous one ended on a clock that starts at 100 s; the
  // gripper calls take 0.1 s.
  ExecutedPath path;
  double clock = 100.0;
  std::vector<double> started;
  for (const ExecutionStep& step : plan.steps) {
    const double duration =
        step.kind == ExecutionStep::Kind::kMove ? step.cartesian.back().time_s : 0.1;
    started.push_back(clock);
    path.record(step, clock, clock + duration);
    EXPECT_EQ(path.complete(),
              step.name == "release" || step.name == "retreat" || step.name == "clear")
        << step.name;
    clock += duration + 0.25;
  }
  ASSERT_TRUE(path.complete());
  // Time 0 is the descent's start; the approach (before) and the clear (after) are left out.
  EXPECT_DOUBLE_EQ(path.origin(), started[1]);
  const auto& steps = plan.steps;
  EXPECT_EQ(path.times().size(),
            steps[1].cartesian.size() + steps[3].cartesian.size() + steps[5].cartesian.size());
  EXPECT_LT((path.positions().front() - steps[1].cartesian.front().position_m).norm(), 1e-12);
  EXPECT_LT((path.positions().back() - steps[5].cartesian.back().position_m).norm(), 1e-12);
  for (std::size_t k = 1; k < path.times().size(); ++k)
    ASSERT_GT(path.times()[k], path.times()[k - 1]) << k;
  // The carry's samples at the carry's send time, its own profile kept.
  const double carry_start = started[3] - started[1];
  const std::size_t first_carry = steps[1].cartesian.size();
  EXPECT_NEAR(path.times()[first_carry], carry_start, 1e-9);
  EXPECT_NEAR(path.times()[first_carry + 5] - path.times()[first_carry],
              steps[3].cartesian[5].time_s, 1e-9);
  // The grasp when its call returned (between the descent and the carry), the release after
  // the carry and before the retreat.
  EXPECT_NEAR(path.graspTime(), started[2] + 0.1 - started[1], 1e-9);
  EXPECT_NEAR(path.releaseTime(), started[4] + 0.1 - started[1], 1e-9);
  EXPECT_LT(path.graspTime(), carry_start);
  EXPECT_LT(path.releaseTime(), started[5] - started[1]);
}

TEST(ExecutedPath, AMoveSentBeforeThePreviousEndOnACoarseClockStartsAtThatEnd) {
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  const ExecutionPlan plan = executor.plan(Eigen::Vector2d(0.1, 0.15), Eigen::Vector2d(0.02, 0.0),
                                           0.0, PandaLimits::ready());
  ExecutedPath path;
  // Every step "sent" at clock 5 (a clock that stood still): each move follows the previous one.
  for (const ExecutionStep& step : plan.steps) path.record(step, 5.0, 5.0);
  ASSERT_TRUE(path.complete());
  for (std::size_t k = 1; k < path.times().size(); ++k)
    ASSERT_GT(path.times()[k], path.times()[k - 1]) << k;
  const double descend = plan.steps[1].cartesian.back().time_s;
  EXPECT_NEAR(path.graspTime(), descend, 1e-12);
  EXPECT_GE(path.releaseTime(), path.graspTime());
}

TEST(ExecutedPath, WithoutADescentNothingIsRecorded) {
  const ActionExecutor executor(cellKinematics(), ExecutorParams{});
  ExecutedPath path;
  for (const ExecutionStep& step : executor.clearOut(PandaLimits::ready()).steps)
    path.record(step, 1.0, 2.0);
  EXPECT_FALSE(path.complete());
  EXPECT_TRUE(path.times().empty());
}

}  // namespace
}  // namespace rope_mpc

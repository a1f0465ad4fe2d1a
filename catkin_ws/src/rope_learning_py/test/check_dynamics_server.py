#!/usr/bin/env python3
"""rostest node for dynamics_server.test: calls /dynamics/rollout like the planner does."""

import unittest

import numpy as np
import rospy
import rostest
import torch

from rope_common.conversions import (
    RolloutBatch,
    numpy_to_rollout_request,
    rollout_response_to_numpy,
)
from rope_learning.dynamics.rollout import rollout_costs
from rope_msgs.srv import Rollout


def rope(bend: float) -> np.ndarray:
    s = np.linspace(-0.4, 0.4, 65)
    return np.stack([s, bend * np.cos(np.pi * s / 0.8)], 1)


class DynamicsServerTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.wait_for_service("/dynamics/rollout", timeout=60)
        cls.call = rospy.ServiceProxy("/dynamics/rollout", Rollout)

    def request(self, k=6, t=4, goal=True, states=True):
        rng = np.random.default_rng(0)
        nodes = rng.integers(0, 65, (k, t))
        deltas = rng.uniform(-0.03, 0.03, (k, t, 2))
        batch = RolloutBatch(rope(0.0), nodes, deltas, rope(0.1) if goal else None, states)
        return numpy_to_rollout_request(batch), batch

    def test_answers_costs_and_states_that_agree(self) -> None:
        req, batch = self.request()
        costs, states = rollout_response_to_numpy(self.call(req), 6, 4, True, True)
        self.assertEqual(states.shape, (6, 4, 65, 2))
        # The grasped node follows its action, to within a centimetre of the commanded move.
        moved = (
            states[:, 0][np.arange(6), batch.grasp_nodes[:, 0]] - rope(0.0)[batch.grasp_nodes[:, 0]]
        )
        np.testing.assert_allclose(moved, batch.displacements_m[:, 0], atol=0.01)
        expected = rollout_costs(torch.tensor(states), torch.tensor(rope(0.1))).numpy()
        np.testing.assert_allclose(costs, expected, rtol=1e-4)
        # Without a goal and without states: an empty answer, still a success.
        req, _ = self.request(goal=False, states=False)
        costs, states = rollout_response_to_numpy(self.call(req), 6, 4, False, False)
        self.assertEqual(costs.size, 0)
        self.assertIsNone(states)

    def test_refuses_malformed_requests_and_keeps_serving(self) -> None:
        cases = []
        req, _ = self.request()
        req.grasp_nodes = list(req.grasp_nodes)
        req.grasp_nodes[5] = 70
        cases.append((req, "Rollout.grasp_nodes[5] is 70, expected 0..64"))
        req, _ = self.request()
        req.displacements_m = list(req.displacements_m)
        req.displacements_m[3] = float("nan")
        cases.append((req, "Rollout.displacements_m"))
        req, _ = self.request()
        req.displacements_m = list(req.displacements_m)[:-2]
        cases.append((req, "Rollout.displacements_m has 46 values, expected"))
        req, _ = self.request()
        req.start.points = req.start.points[:64]
        cases.append((req, "Rollout.start.points has 64 points, expected 65"))
        for bad, text in cases:
            answer = self.call(bad)
            self.assertFalse(answer.success)
            self.assertIn(text, answer.message)
            self.assertEqual(len(answer.costs), 0)
        req, _ = self.request(k=2, t=1)
        self.assertTrue(self.call(req).success)


if __name__ == "__main__":
    rospy.init_node("check_dynamics_server")
    rostest.rosrun("rope_learning_py", "dynamics_server", DynamicsServerTest)

"""The paper's distance between rope states: the average deviation (mean point distance, metres)."""

import numpy as np


def deviation(state: np.ndarray, goal: np.ndarray) -> float:
    """Average deviation, the smaller over the two orderings of the goal (a rope has no
    preferred end).

    @param state: [N, 2] points in metres. @param goal: [N, 2] points in metres."""
    forward = np.linalg.norm(state - goal, axis=1).mean()
    backward = np.linalg.norm(state - goal[::-1], axis=1).mean()
    return float(min(forward, backward))

"""identify_sim_params end to end on the real simulator (tiny recordings), and its readers of
trial rosbags: the actions a trial executed, and a clear message for a bag without the topics."""

import json

import numpy as np
import pytest
import rosbag
import rospy

from rope_common.conversions import numpy_to_rope_state
from rope_common.testing import rosrun
from rope_learning.sysid import motion as motion_io
from rope_msgs.msg import ActionPlan, PlannerStatus, RopeAction


def identify(*args):
    return rosrun("rope_learning_py", "identify_sim_params", "--quiet", *args, timeout=600)


@pytest.fixture(scope="module")
def hidden_recording(tmp_path_factory):
    """Two sequences of three drags of a rope whose friction the tool is not told (0.25)."""
    out = tmp_path_factory.mktemp("sysid") / "hidden.h5"
    made = rosrun(
        "panda_bullet_sim",
        "generate_dataset",
        "--kind",
        "dynamics",
        "--count",
        2,
        "--steps",
        3,
        "--no-images",
        "--seed",
        5,
        "--out",
        out,
        "--set",
        "friction_coefficient=0.25",
    )
    assert made.returncode == 0, made.stderr
    return out


def test_identifies_friction_and_resumes(hidden_recording, tmp_path):
    args = [
        "--data",
        hidden_recording,
        "--out",
        tmp_path / "run",
        "--keys",
        "friction_coefficient",
        "--population",
        6,
        "--elites",
        2,
        "--iterations",
        4,
        "--polish-rounds",
        4,
        "--scan",
        3,
        "--horizon",
        3,
        "--reference",
        "friction_coefficient=0.25",
        "--json",
    ]
    run = identify(*args)
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout)
    print(found)
    assert abs(found["found_values"]["friction_coefficient"] - 0.25) < 0.025
    costs = found["costs"]
    assert costs["found"]["one_step_m"] < costs["start"]["one_step_m"] / 2
    assert costs["found"]["one_step_m"] < 1.5 * costs["reference"]["one_step_m"] + 2e-4
    # The params file is one the simulator takes.
    check = rosrun(
        "panda_bullet_sim", "replay_motion", "--check", "--params", tmp_path / "run/params.yaml"
    )
    assert check.returncode == 0, check.stderr
    assert "friction_coefficient: 0.2" in check.stdout
    report = json.loads((tmp_path / "run/report.json").read_text())
    assert len(report["scan"]["friction_coefficient"]) == 4  # the grid and the found value
    assert report["scan_spread"]["friction_coefficient"] > 2
    assert (tmp_path / "run/scan.png").stat().st_size > 0
    # Again: every replay comes from the cache, and the answer is the same.
    again = identify(*args)
    assert again.returncode == 0, again.stderr
    report = json.loads((tmp_path / "run/report.json").read_text())
    assert report["cem"]["from_cache"] == report["cem"]["replays"]
    assert json.loads(again.stdout)["found_values"] == found["found_values"]
    # Other settings in the same folder are refused, not mixed in.
    other = identify(*args[:-1], "--seed", 3)
    assert other.returncode == 1
    assert "other settings (seed: 0 there, 3 now)" in other.stderr


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--keys", "stiffness"], "--keys names stiffness: not searchable"),
        (["--range", "damping_per_s=5:1"], "range of damping_per_s is 5.0:1.0"),
        (
            ["--keys", "friction_coefficient", "--range", "friction_coefficient=0.1:9"],
            "friction_coefficient is 9, expected 0 to 5",
        ),
        (["--range", "friction=0.1:0.5"], "friction is not among --keys"),
        (["--set", "bending=1"], "unknown rope parameter 'bending'"),
        (["--elites", "30"], "elites is 30"),
    ],
)
def test_bad_options_are_refused_naming_them(hidden_recording, tmp_path, option, message):
    run = identify("--data", hidden_recording, "--out", tmp_path / "run", *option)
    assert run.returncode == 2, run.stderr
    assert message in run.stderr


def write_bag(path, topics, drags=4, fail_at=2):
    """A trial as run_trial records it: plans (one action each), statuses, true and estimated
    states; the action of plan ``fail_at`` fails (the next plan comes at the same step)."""
    rng = np.random.default_rng(0)
    true = np.stack([np.linspace(-0.3, 0.3, 65), np.zeros(65)], axis=1)
    with rosbag.Bag(str(path), "w") as bag:
        t, step = 1.0, 0
        for k in range(drags + 1):
            stamp = rospy.Time.from_sec(t)
            estimate = true + np.array([0.0, 0.004])  # nearest true point: the same index
            estimate[10] = true[12]  # but the estimate's node 10 lies over the true node 12
            if "/rope/state_true" in topics:
                bag.write("/rope/state_true", numpy_to_rope_state(true, stamp), stamp)
            if "/rope/state" in topics:
                bag.write("/rope/state", numpy_to_rope_state(estimate, stamp), stamp)
            status = PlannerStatus(state=1, step=step)
            status.header.stamp = stamp
            if "/mppi/status" in topics:
                bag.write("/mppi/status", status, rospy.Time.from_sec(t + 0.01))
            if k == drags:
                status.state = 5
                if "/mppi/status" in topics:
                    bag.write("/mppi/status", status, rospy.Time.from_sec(t + 0.03))
                break
            plan = ActionPlan(actions=[RopeAction(10, 0.01 * (k + 1), 0.0)])
            plan.header.stamp = stamp
            if "/mppi/plan" in topics:
                bag.write("/mppi/plan", plan, rospy.Time.from_sec(t + 0.02))
            if k != fail_at:
                step += 1
                true = true + rng.normal(0, 0.002, size=2)
            t += 5.0


def test_reads_the_actions_a_trial_executed(tmp_path):
    path = tmp_path / "trial.bag"
    write_bag(path, ["/rope/state_true", "/rope/state", "/mppi/plan", "/mppi/status"])
    recorded = motion_io.from_bags([str(path)], "true", chunk=10)
    # Plans 0 and 1 executed, plan 2 failed, plan 3 executed: runs of two and one.
    assert [s.steps for s in recorded.sequences] == [2, 1]
    assert recorded.source["skipped"] == 1
    assert recorded.sequences[0].nodes.tolist() == [12, 12]  # the true node under the gripper
    assert recorded.sequences[0].deltas[1].tolist() == [0.02, 0.0]
    assert recorded.sequences[1].deltas[0].tolist() == [0.04, 0.0]
    assert recorded.sequences[0].rope_length_m == pytest.approx(0.6, abs=1e-6)
    estimated = motion_io.from_bags([str(path)], "estimated", chunk=1)
    assert [s.steps for s in estimated.sequences] == [1, 1, 1]
    assert estimated.sequences[0].nodes.tolist() == [10]


def test_a_bag_without_the_topics_names_them(tmp_path):
    path = tmp_path / "states_only.bag"
    write_bag(path, ["/rope/state_true"])
    with pytest.raises(motion_io.MotionError, match="no /mppi/plan, /mppi/status"):
        motion_io.from_bags([str(path)], "true")
    run = identify("--bag", path, "--out", tmp_path / "run", "--states", "estimated")
    assert run.returncode == 1
    assert "the bag has no /mppi/plan, /mppi/status, /rope/state (recorded topics: " in run.stderr

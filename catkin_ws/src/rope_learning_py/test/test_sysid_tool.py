"""identify_sim_params end to end on the real simulator (tiny recordings), and its readers of
trial rosbags: the actions a trial executed (with the TCP paths the arm took, replayed by the
simulator), and a clear message for a bag without the topics."""

import json

import numpy as np
import pytest
import rosbag
import rospy
from geometry_msgs.msg import Point

from rope_common.conversions import numpy_to_rope_state
from rope_common.testing import rosrun
from rope_learning.sysid import motion as motion_io
from rope_msgs.msg import ActionPlan, ExecutedAction, PlannerStatus, RopeAction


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
        (["--evaluate-states", "true"], "--evaluate-states is for --bag"),
    ],
)
def test_bad_options_are_refused_naming_them(hidden_recording, tmp_path, option, message):
    run = identify("--data", hidden_recording, "--out", tmp_path / "run", *option)
    assert run.returncode == 2, run.stderr
    assert message in run.stderr


def executed_action(step, start_s, at, delta):
    """An ExecutedAction as mppi_node publishes it: down from 5 cm onto ``at`` (x, y) in 0.5 s,
    the grasp, a 1 s carry by ``delta`` lifted 2 cm, the release, back up in 0.5 s."""
    msg = ExecutedAction(step=step, action=RopeAction(10, float(delta[0]), float(delta[1])))
    msg.header.stamp = rospy.Time.from_sec(start_s)
    msg.header.frame_id = "table"
    grasp = np.array([at[0], at[1], 0.006])
    target = grasp + np.array([delta[0], delta[1], 0.0])
    up = np.array([0.0, 0.0, 0.05])
    samples = [(0.01 * k, grasp + up * (1 - k / 50)) for k in range(51)]
    for k in range(1, 101):
        u = k / 100
        lift = np.array([0.0, 0.0, 0.02 * np.sin(np.pi * u)])
        samples.append((0.6 + 0.01 * k, grasp + (target - grasp) * u * u * (3 - 2 * u) + lift))
    samples += [(1.7 + 0.01 * k, target + up * k / 50) for k in range(1, 51)]
    msg.time_s = [t for t, _ in samples]
    msg.tcp_m = [Point(*p) for _, p in samples]
    msg.grasp_time_s, msg.release_time_s = 0.55, 1.65
    return msg


def write_bag(path, topics, drags=4, fail_at=2):
    """A trial as run_trial records it: plans (one action each), statuses, true and estimated
    states, the executed actions' paths; the action of plan ``fail_at`` fails (the next plan
    comes at the same step)."""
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
                if "/executor/action" in topics:
                    msg = executed_action(
                        step,
                        t + 1.0,
                        true[12],
                        plan.actions[0].displacement_x_m * np.array([1.0, 0.0]),
                    )
                    bag.write("/executor/action", msg, rospy.Time.from_sec(t + 3.0))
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


def test_reads_and_replays_the_paths_the_arm_took(tmp_path):
    path = tmp_path / "trial.bag"
    topics = ["/rope/state_true", "/rope/state", "/mppi/plan", "/mppi/status", "/executor/action"]
    write_bag(path, topics)
    recorded = motion_io.from_bags([str(path)], "true", chunk=10)
    assert recorded.path_actions == 3 and recorded.source["path_actions"] == 3
    first = recorded.sequences[0].paths[1]
    assert first.tcp_m.shape == (201, 3)
    assert first.time_s[0] == 0.0 and first.release_time_s == pytest.approx(1.65)
    # The replay covers the interval between the observations (1 s before, 4 s after its start).
    assert (first.from_s, first.until_s) == pytest.approx((-1.0, 4.0))
    np.testing.assert_allclose(first.tcp_m[150, :2] - first.tcp_m[50, :2], [0.02, 0.0], atol=1e-12)
    scripted = motion_io.from_bags([str(path)], "true", chunk=10, replay="scripted")
    assert scripted.path_actions == 0
    assert [s.steps for s in scripted.sequences] == [s.steps for s in recorded.sequences]
    # Written as version 2 and replayed by the simulator along the paths.
    motion_file = tmp_path / "motion.txt"
    motion_io.write_motion(recorded, motion_file)
    text = motion_file.read_text()
    assert text.startswith("rope_motion 2\n") and text.count("\npath 12 ") == 3
    assert " 201 0.55 1.65 -1.0 4.0\n" in text
    replay = rosrun(
        "panda_bullet_sim",
        "replay_motion",
        "--motion",
        motion_file,
        "--horizon",
        1,
        "--json",
        timeout=120,
    )
    assert replay.returncode == 0, replay.stderr
    result = json.loads(replay.stdout)
    assert result["transitions"] == 3 and result["failed"] == 0
    # Identified from the estimates along the paths, measured on the true states too.
    run = identify(
        "--bag", path, "--out", tmp_path / "run", "--states", "estimated",
        "--evaluate-states", "true", "--keys", "friction_coefficient", "--population", 4,
        "--elites", 2, "--iterations", 1, "--polish-rounds", 0, "--scan", 0, "--json",
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    report = json.loads((tmp_path / "run/report.json").read_text())
    assert report["source"]["path_actions"] == 3 and report["source"]["replay"] == "auto"
    assert "/rope/state_true" in report["evaluated_on"]["path"]
    assert set(report["evaluated_on"]) == {"path", "start", "found"}
    # A bag from before mppi_node published the paths: --replay path names the topic.
    old = tmp_path / "old.bag"
    write_bag(old, topics[:-1])
    assert motion_io.from_bags([str(old)], "true").path_actions == 0
    with pytest.raises(motion_io.MotionError, match="no /executor/action .*--replay scripted"):
        motion_io.from_bags([str(old)], "true", replay="path")
    with pytest.raises(motion_io.MotionError, match="replay is 'drag'"):
        motion_io.from_bags([str(path)], "true", replay="drag")


def test_a_bag_without_the_topics_names_them(tmp_path):
    path = tmp_path / "states_only.bag"
    write_bag(path, ["/rope/state_true"])
    with pytest.raises(motion_io.MotionError, match="no /mppi/plan, /mppi/status"):
        motion_io.from_bags([str(path)], "true")
    run = identify("--bag", path, "--out", tmp_path / "run", "--states", "estimated")
    assert run.returncode == 1
    assert "the bag has no /mppi/plan, /mppi/status, /rope/state (recorded topics: " in run.stderr

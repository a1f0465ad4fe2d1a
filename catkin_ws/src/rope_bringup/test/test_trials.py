"""rope_bringup.trial_analysis and .goals without a running stack: L(t) from a real rosbag
written here with known deviations, the summary and plot, and the goal sources' clear errors."""

import json
import math
import multiprocessing
import os
import re
import time

import numpy as np
import pytest
import rosbag
import rospy

from rope_bringup import goals, trial_analysis
from rope_common.conversions import numpy_to_rope_state
from rope_common.metrics import deviation
from rope_msgs.msg import ActionPlan, PlannerStatus


def rope() -> np.ndarray:
    s = np.linspace(0.0, 1.0, 65)
    return np.stack([s - 0.5, 0.1 * np.sin(2 * math.pi * s)], axis=1)


def status(state: int, step: int, planning_s: float, stamp: float) -> PlannerStatus:
    msg = PlannerStatus(state=state, step=step, planning_time_s=planning_s)
    msg.header.stamp = rospy.Time.from_sec(stamp)
    return msg


def write_trial(path: str, offsets_m: list[float], outcome: int = PlannerStatus.STOPPED) -> None:
    """A trial of len(offsets_m) - 1 actions: before action t the true rope is the goal moved by
    offsets_m[t] sideways (and reversed, which the deviation must not mind)."""
    with rosbag.Bag(path, "w") as bag:
        write_trial_messages(bag, offsets_m, outcome)


def write_trial_messages(bag, offsets_m: list[float], outcome: int) -> None:
    goal = rope()
    t = lambda s: rospy.Time.from_sec(s)  # noqa: E731
    bag.write("/rope/goal", numpy_to_rope_state(goal, t(0.5)), t(0.5))
    for step, offset in enumerate(offsets_m):
        base = 1.0 + step
        true = (goal + np.array([0.0, offset]))[::-1]
        bag.write("/rope/state_true", numpy_to_rope_state(true, t(base)), t(base))
        estimate = goal + np.array([0.0, 2 * offset])
        bag.write("/rope/state", numpy_to_rope_state(estimate, t(base)), t(base))
        if step == len(offsets_m) - 1:
            bag.write("/mppi/status", status(outcome, step, 0.5, base + 0.05), t(base + 0.05))
            break
        bag.write(
            "/mppi/status",
            status(PlannerStatus.PLANNING, step, 0.5, base + 0.05),
            t(base + 0.05),
        )
        plan = ActionPlan()
        plan.header.stamp = t(base)  # the observation it planned from
        bag.write("/mppi/plan", plan, t(base + 0.1))
        bag.write(
            "/mppi/status",
            status(PlannerStatus.EXECUTING, step, 1.0 + step, base + 0.2),
            t(base + 0.2),
        )
        # The true rope jumps during the action; the analysis must take the observation's.
        moved = goal + np.array([0.0, 0.5])
        bag.write("/rope/state_true", numpy_to_rope_state(moved, t(base + 0.5)), t(base + 0.5))


def test_l_of_t_is_read_at_each_observation_the_planner_used(tmp_path):
    path = str(tmp_path / "trial.bag")
    write_trial(path, [0.04, 0.03, 0.02, 0.01])
    curve = trial_analysis.analyze_bag(path)
    assert curve.steps == [0, 1, 2, 3]
    np.testing.assert_allclose(curve.true_m, [0.04, 0.03, 0.02, 0.01], atol=1e-9)
    np.testing.assert_allclose(curve.estimated_m, [0.08, 0.06, 0.04, 0.02], atol=1e-9)
    np.testing.assert_allclose(curve.estimate_error_m, [0.04, 0.03, 0.02, 0.01], atol=1e-9)
    np.testing.assert_allclose(curve.planning_s[:3], [1.0, 2.0, 3.0])
    assert curve.outcome == "STOPPED"
    assert curve.at(0) == pytest.approx(0.04) and curve.at(60) == pytest.approx(0.01)


def test_summary_csv_and_plot(tmp_path):
    paths = []
    for i, offsets in enumerate([[0.04, 0.01], [0.06, 0.03]]):
        paths.append(str(tmp_path / f"t{i}.bag"))
        write_trial(paths[-1], offsets, PlannerStatus.REACHED if i == 0 else PlannerStatus.STOPPED)
    curves = [trial_analysis.analyze_bag(p) for p in paths]
    s = trial_analysis.summary(curves)
    assert s["trials"] == 2
    assert s["mean_L0_m"] == pytest.approx(0.05)
    assert s["mean_L60_m"] == pytest.approx(0.02)
    assert s["share_L60_below_2cm"] == pytest.approx(0.5)
    assert s["outcomes"] == {"REACHED": 1, "STOPPED": 1}
    assert s["mean_median_estimate_error_m"] == pytest.approx((0.025 + 0.045) / 2)
    csv_path, png_path = tmp_path / "l.csv", tmp_path / "l.png"
    assert (
        trial_analysis.analyze_main([*paths, "--csv", str(csv_path), "--plot", str(png_path)]) == 0
    )
    assert len(csv_path.read_text().splitlines()) == 1 + 4
    assert png_path.stat().st_size > 1000


def test_analysis_refuses_what_it_cannot_read(tmp_path, capsys):
    not_a_bag = tmp_path / "x.bag"
    not_a_bag.write_text("no bag")
    assert trial_analysis.analyze_main([str(not_a_bag)]) == 1
    assert "cannot be read as a rosbag" in capsys.readouterr().err
    no_goal = str(tmp_path / "no_goal.bag")
    with rosbag.Bag(no_goal, "w") as bag:
        bag.write("/rope/state_true", numpy_to_rope_state(rope()), rospy.Time(1))
    with pytest.raises(trial_analysis.TrialError, match="no goal"):
        trial_analysis.analyze_bag(no_goal)


def test_a_killed_recording_is_named_and_reindexed_on_request(tmp_path, capsys):
    path = str(tmp_path / "killed.bag")

    def record_and_die() -> None:  # as a recorder killed with SIGKILL: no index written
        bag = rosbag.Bag(path, "w")
        write_trial_messages(bag, [0.10, 0.06, 0.03], PlannerStatus.STOPPED)
        bag.flush()  # the chunk written, as a recorder's earlier chunks are when it is killed
        bag._file.flush()  # out of Python's buffer into the file
        os._exit(0)

    child = multiprocessing.get_context("fork").Process(target=record_and_die)
    child.start()
    child.join(30)
    out = ["--csv", str(tmp_path / "t.csv"), "--plot", str(tmp_path / "t.png")]
    assert trial_analysis.analyze_main([path, *out]) == 1
    err = capsys.readouterr().err
    assert f"{path}: the bag is not indexed" in err and f"rosbag reindex {path}" in err
    assert trial_analysis.analyze_main(["--reindex", path, *out]) == 0
    curve = trial_analysis.analyze_bag(path)  # reindexed in place
    np.testing.assert_allclose(curve.true_m, [0.10, 0.06, 0.03], atol=1e-9)


def test_deviation_takes_the_better_ordering():
    a = rope()
    assert deviation(a, a[::-1]) == 0.0
    assert deviation(a + [0.0, 0.02], a) == pytest.approx(0.02)


def test_goal_files_are_checked_with_the_field_named(tmp_path):
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"points_m": rope().tolist()}))
    np.testing.assert_allclose(goals.goal_from_state_file(str(good)), rope())
    cases = {
        "not json": "not JSON",
        json.dumps({"points": []}): "no 'points_m'",
        json.dumps({"points_m": rope()[:64].tolist()}): "shape (64, 2)",
        json.dumps({"points_m": [[float("nan"), 0.0]] * 65}): "non-finite",
    }
    for text, message in cases.items():
        path = tmp_path / "bad.json"
        path.write_text(text)
        with pytest.raises(goals.GoalError, match=re.escape(message)):
            goals.goal_from_state_file(str(path))
    with pytest.raises(goals.GoalError, match="No such file"):
        goals.goal_from_state_file(str(tmp_path / "missing.json"))
    with pytest.raises(goals.GoalError, match="expected 0 .. 4294967295"):
        goals.goal_from_seed(-1)


def test_set_goal_exits_non_zero_with_the_reason(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"points_m": [[0.0, 0.0]] * 3}))
    assert goals.main(["--state", str(bad)]) == 1
    assert "shape (3, 2), expected (65, 2)" in capsys.readouterr().err
    assert goals.main(["--image", str(tmp_path / "missing.png")]) == 1
    assert "is not a file" in capsys.readouterr().err


def test_goal_from_an_image_with_and_without_the_symmetries(tmp_path):
    """The shipped perception model on a drawn rope (no refinement): both settings give 65 finite
    points in metres inside the workspace, and the two estimates differ (a median of 8 answers)."""
    import cv2

    image = np.full((224, 224, 3), 255, np.uint8)
    cv2.line(image, (40, 100), (180, 130), (40, 40, 200), 5)  # BGR: a red rope on white
    path = tmp_path / "goal.png"
    cv2.imwrite(str(path), image)
    checkpoint = goals.default_checkpoint()
    eight = goals.goal_from_image(str(path), checkpoint, False, 1.0)
    one = goals.goal_from_image(str(path), checkpoint, False, 1.0, symmetries=1)
    for points in (eight, one):
        assert points.shape == (65, 2) and np.isfinite(points).all()
        assert np.abs(points).max() < 0.5
    assert not np.allclose(eight, one)
    with pytest.raises(goals.GoalError, match="invalid choice: 3"):
        goals.goal_from_image(str(path), checkpoint, False, 1.0, symmetries=3)


def test_experiment_pairs_are_near_reachable_and_reused(tmp_path):
    """choose_pair through the real rope_state_for_seed and reachable_points: the goal lies
    within the radius's reach of the start, every point of both is reachable, the choice is
    written and read back, and a different radius on the same folder is refused."""
    from rope_bringup import experiment  # noqa: PLC0415

    chosen = experiment.choose_pair(tmp_path, 0, 100, 0.3, "bspline")
    start = np.asarray(chosen["start_points_m"])
    goal = goals.goal_from_state_file(str(experiment.pair_path(tmp_path, 0)))
    np.testing.assert_allclose(start, goals.goal_from_seed(chosen["start_seed"]))
    assert chosen["goal_seed"] == chosen["start_seed"] + experiment.GOAL_SEED_OFFSET
    assert deviation(start, goal) == pytest.approx(chosen["L0_m"])
    assert 0.02 < chosen["L0_m"] < 0.3
    assert goals.all_reachable(np.concatenate([start, goal]))
    assert experiment.choose_pair(tmp_path, 0, 100, 0.3, "bspline") == chosen
    with pytest.raises(goals.GoalError, match="chosen with --goal-radius-m 0.3"):
        experiment.choose_pair(tmp_path, 0, 100, 0.2, "bspline")
    with pytest.raises(goals.GoalError, match="chosen with --layout bspline, not clear"):
        experiment.choose_pair(tmp_path, 0, 100, 0.3, "clear")
    # A radius of 0 is the start's own rope.
    same = goals.goal_near_seed(chosen["goal_seed"], chosen["start_seed"], 0.0)
    assert deviation(start, same) < 0.005


def test_clear_experiment_pairs_are_clear_reachable_and_laid_from_a_file(tmp_path):
    """The default layout: both ropes clear of themselves and reachable, the start written as a
    state file for run_trial --start-state, the choice read back."""
    from rope_bringup import experiment, layouts  # noqa: PLC0415

    chosen = experiment.choose_pair(tmp_path, 0, 100, 0.3)
    assert chosen["layout"] == "clear"
    start = goals.goal_from_state_file(str(experiment.start_state_path(tmp_path, 0)))
    goal = goals.goal_from_state_file(str(experiment.pair_path(tmp_path, 0)))
    np.testing.assert_allclose(start, chosen["start_points_m"])
    for rope in (start, goal):
        assert layouts.strand_gap_m(rope, 0.1) >= experiment.MIN_STRAND_GAP_M
    assert goals.all_reachable(np.concatenate([start, goal]))
    assert 0.02 < chosen["L0_m"] < 0.3
    assert experiment.choose_pair(tmp_path, 0, 100, 0.3) == chosen
    with pytest.raises(goals.GoalError, match="--layout is 'loops'"):
        experiment.choose_pair(tmp_path, 1, 100, 0.3, "loops")


def test_experiment_pairs_keep_inside_the_workspace(tmp_path):
    """Seed 4104 (pair 4's first candidate that is clear and reachable) has a goal 0.54 m from
    the table centre, beyond the 1 m workspace that mppi_node accepts: choose_pair passes it by."""
    from rope_bringup import experiment  # noqa: PLC0415

    skipped = np.concatenate(experiment._clear_pair(4104, 0.3))
    assert np.abs(skipped).max() > experiment.WORKSPACE_HALF_M
    assert goals.all_reachable(skipped)
    chosen = experiment.choose_pair(tmp_path, 4, 100, 0.3)
    assert chosen["start_seed"] > 4104
    both = np.concatenate([chosen["start_points_m"], chosen["points_m"]])
    assert np.abs(both).max() <= experiment.WORKSPACE_HALF_M - experiment.EDGE_MARGIN_M


def test_reachability_and_near_goal_errors():
    assert not goals.all_reachable(np.array([[0.0, 0.0], [0.45, 0.45]]))  # far corner
    assert goals.all_reachable(np.array([[0.0, 0.0], [-0.1, 0.3]]))
    with pytest.raises(goals.GoalError, match="radius is 2.0 m"):
        goals.goal_near_seed(1, 2, 2.0)
    with pytest.raises(goals.GoalError, match="near seed is -3"):
        goals.goal_near_seed(1, -3, 0.1)


def test_experiment_report_keeps_a_record_per_trial_that_outlives_the_bags(tmp_path, capsys):
    """report reads the bags once into DIR/trials records; with the bags gone the same results
    come from the records, a trial marked done with neither is named, not counted."""
    from rope_bringup import experiment  # noqa: PLC0415

    (tmp_path / "bags").mkdir()
    for method, pair, offsets in [("mppi", 0, [0.04, 0.01]), ("greedy", 0, [0.04, 0.03])]:
        bag = experiment.bag_path(tmp_path, method, pair)
        write_trial(str(bag), offsets)
        bag.with_suffix(".done").write_text(json.dumps({"commit": "abc1234"}) + "\n")
    first = experiment.report(tmp_path)
    assert first["mppi"]["mean_L60_m"] == pytest.approx(0.01)
    assert first["greedy"]["mean_L60_m"] == pytest.approx(0.03)
    record = json.loads(experiment.curve_path(tmp_path, "mppi", 0).read_text())
    assert record["curve"]["bag"] == "bags/mppi_pair000.bag" and record["commit"] == "abc1234"
    for bag in (tmp_path / "bags").glob("*.bag"):
        bag.unlink()
    experiment.bag_path(tmp_path, "mppi", 1).with_suffix(".done").write_text("{}\n")
    assert experiment.report(tmp_path) == first
    err = capsys.readouterr().err
    assert "skipped mppi_pair001:" in err and "mppi_pair001.bag: marked done, but neither" in err
    table = (tmp_path / "results.md").read_text()
    assert "| MPPI (ours) | 1 |" in table
    assert "| mppi_pair000 | 4.00 | 1.00 | 1.00 | 1.00 | 1 | STOPPED | 2.50 |" in table
    assert experiment.finished_pairs(tmp_path, "mppi") == [0, 1]
    for marker in (tmp_path / "bags").glob("*.done"):
        marker.unlink()
    assert experiment.finished_pairs(tmp_path, "mppi") == [0]  # the record alone counts
    assert experiment.report(tmp_path) == first


def test_experiment_parts_merge_into_the_report_of_one_folder(tmp_path, capsys):
    """Pairs split over two folders (two jobs) and merged report what one folder of all the
    trials reports; a part that disagrees on a record is refused, naming both files."""
    from rope_bringup import experiment  # noqa: PLC0415

    trials = {0: [0.05, 0.02], 1: [0.04, 0.01], 2: [0.06, 0.03]}
    whole, parts = tmp_path / "whole", [tmp_path / "a", tmp_path / "b"]
    for pair, offsets in trials.items():
        for folder in (whole, parts[0] if pair < 2 else parts[1]):
            experiment.choose_pair(folder, pair, 100, 0.3)
            bag = experiment.bag_path(folder, "mppi", pair)
            bag.parent.mkdir(parents=True, exist_ok=True)
            write_trial(str(bag), offsets)
            bag.with_suffix(".done").write_text("{}\n")
            experiment.report(folder)  # writes the trial's record, as run does after a trial
    merged = experiment.merge(tmp_path / "merged", parts)
    assert merged == experiment.report(whole) and merged["mppi"]["trials"] == 3
    assert (tmp_path / "merged" / "results.md").read_text() == (whole / "results.md").read_text()
    record = experiment.curve_path(parts[1], "mppi", 2)
    record.write_text(record.read_text().replace('"commit": null', '"commit": "other"'))
    with pytest.raises(ValueError, match="mppi_pair002.json and .* differ"):
        experiment.merge(tmp_path / "merged", parts)
    assert experiment.main(["merge", "--out", str(tmp_path / "m2"), str(tmp_path / "none")]) == 1
    assert "has no pairs/ folder" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        experiment.main(["run", "--pairs", "4", "--pairs-from", "4"])
    assert "--pairs-from 4 and --pairs-to 4" in capsys.readouterr().err


def test_a_service_call_that_never_answers_is_bounded():
    from rope_bringup.trial_runner import call_within

    class Hung:
        resolved_name = "/sim/reset"

        def __call__(self, **request):
            time.sleep(5.0)

    began = time.monotonic()
    with pytest.raises(TimeoutError, match="/sim/reset did not answer within 0.3 s"):
        call_within(Hung(), 0.3, seed=1)
    assert time.monotonic() - began < 2.0

    def fails(**request):
        raise ValueError(f"refused {request}")

    fails.resolved_name = "/x"
    with pytest.raises(ValueError, match="refused"):
        call_within(fails, 1.0, seed=2)
    assert call_within(lambda **r: r["seed"] + 1, 1.0, seed=2) == 3


def test_a_signal_between_two_trials_stops_the_next_one():
    import os  # noqa: PLC0415
    import signal  # noqa: PLC0415
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    from rope_bringup.trial_runner import SignalForwarder  # noqa: PLC0415

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    try:
        forwarder = SignalForwarder()
        os.kill(os.getpid(), signal.SIGINT)  # no trial running: remembered
        assert forwarder.signal == signal.SIGINT
        sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
        assert forwarder.run(sleeper) == -signal.SIGTERM  # ended at once, not after 60 s
        # While a trial runs, the signal goes on to it.
        forwarder = SignalForwarder()
        sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
        forwarder.child = sleeper
        os.kill(os.getpid(), signal.SIGTERM)
        assert sleeper.wait(timeout=10) == -signal.SIGTERM
        assert forwarder.signal == signal.SIGTERM
    finally:
        signal.signal(signal.SIGINT, before[0])
        signal.signal(signal.SIGTERM, before[1])

"""The demo's trial, on a running stack (``scripts/demo`` starts the stack and calls this).

    python -m rope_bringup.demo --out DIR [--start-seed S] [--steps N] [--bend-m D]

1. The goal is shown as an image, as in the paper: the simulator lays the goal rope (the start
   rope of seed S with its first half bent sideways by D metres, fading out towards the middle),
   its top-down image is saved as DIR/goal.png, and perception (set_goal's default: the network's
   median over the image's 8 symmetries, no refinement) turns that image back into the goal state
   (DIR/goal.json).
2. One recorded closed-loop trial from the rope of seed S toward that goal (run_trial, printing
   L(t) as it goes) into DIR/trial.bag.
3. DIR/l_of_t.csv and DIR/l_of_t.png (analyze_trials), and DIR/contact_sheet.png: the start, the
   goal image and the achieved rope, each with the estimated rope drawn over it."""

import argparse
import json
import pathlib
import subprocess
import sys

import cv2
import numpy as np
import rospy
from cv_bridge import CvBridge
from sensor_msgs.msg import Image

from rope_bringup import goals, trial_runner
from rope_common import overlays
from rope_common.conversions import numpy_to_rope_state, rope_state_to_numpy
from rope_common.metrics import deviation
from rope_common.time_series import nearest_in_time
from rope_common.topdown_camera import TopDownCamera
from rope_msgs.srv import ResetRope


def bent(points: np.ndarray, bend_m: float) -> np.ndarray:
    weight = np.clip(1.5 - np.arange(len(points)) / 32.0, 0.0, 1.0)[:, None]
    return points + weight * np.array([0.0, bend_m])


def next_image(after: rospy.Time, timeout_s: float = 60.0) -> np.ndarray:
    """The first top-down image stamped after ``after`` (RGB)."""
    deadline = rospy.Time.now() + rospy.Duration(timeout_s)
    while not rospy.is_shutdown():
        msg = rospy.wait_for_message("/camera/image_topdown", Image, timeout=timeout_s)
        if msg.header.stamp > after:
            return CvBridge().imgmsg_to_cv2(msg, "rgb8")
        if rospy.Time.now() > deadline:
            break
    raise RuntimeError("no new /camera/image_topdown")


def draw(
    image_rgb: np.ndarray,
    points_m: np.ndarray | None,
    camera: TopDownCamera,
    label: str,
    color=(0, 90, 255),
) -> np.ndarray:
    out = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR).copy()
    if points_m is not None:
        overlays.draw_chain(out, camera.table_to_pixel(points_m), color, dots_every=8)
    out = overlays.enlarged(out, size=(448, 448))
    return overlays.put_label(out, label, (8, 24), 0.7, 2)


def contact_sheet(
    bag_path: str,
    goal_image: np.ndarray,
    goal_points: np.ndarray,
    camera: TopDownCamera,
    out_path: str,
) -> None:
    import rosbag  # noqa: PLC0415

    bridge = CvBridge()
    images, estimates, plans = [], [], []
    topics = ["/camera/image_topdown", "/rope/state", "/mppi/plan"]
    with rosbag.Bag(bag_path) as bag:
        for topic, msg, _ in bag.read_messages(topics=topics):
            if topic == "/camera/image_topdown":
                images.append((msg.header.stamp.to_sec(), bridge.imgmsg_to_cv2(msg, "rgb8")))
            elif topic == "/rope/state":
                estimates.append((msg.header.stamp.to_sec(), rope_state_to_numpy(msg)))
            else:
                plans.append(msg.header.stamp.to_sec())
    if not images:
        raise RuntimeError(f"{bag_path} has no top-down images")

    def estimate_at(t: float):
        return nearest_in_time(estimates, t)

    # The start: the first image from the observation the first plan used or later (the bag's
    # first images can predate the reset, still in the rectifier's queue).
    start_stamp = plans[0] if plans else images[0][0]
    first = next((i for i in images if i[0] >= start_stamp - 1e-6), images[0])
    last = images[-1]
    tiles = [
        draw(first[1], estimate_at(first[0]), camera, "start (estimate drawn)"),
        draw(goal_image, goal_points, camera, "goal image (its estimate)", (0, 160, 0)),
        draw(last[1], estimate_at(last[0]), camera, "achieved (estimate drawn)"),
    ]
    cv2.imwrite(out_path, np.concatenate(tiles, axis=1))


def trial_arguments(out: pathlib.Path, start_seed: int, steps: int) -> list[str]:
    """``python -m`` arguments of the demo's trial: run_trial toward ``out/goal.json``."""
    return [
        "rope_bringup.trial_runner",
        *("--start-seed", str(start_seed), "--goal-state", str(out / "goal.json")),
        *("--steps", str(steps), "--bag", str(out / "trial.bag")),
    ]


def analysis_arguments(out: pathlib.Path) -> list[str]:
    """``python -m`` arguments of the demo's L(t): analyze_trials on its bag."""
    return [
        "rope_bringup.trial_analysis",
        str(out / "trial.bag"),
        *("--csv", str(out / "l_of_t.csv"), "--plot", str(out / "l_of_t.png")),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--start-seed", type=int, default=3)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--bend-m", type=float, default=0.20)
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rospy.init_node("demo", anonymous=True)
    camera = TopDownCamera(float(rospy.get_param("/workspace_m", 1.0)))
    reset = rospy.ServiceProxy("/sim/reset", ResetRope)
    rospy.wait_for_service("/sim/reset", timeout=60)

    print("demo: laying the goal rope and taking its picture", file=sys.stderr)
    goal_true = bent(goals.goal_from_seed(args.start_seed), args.bend_m)
    try:
        answer = trial_runner.call_within(
            reset,
            trial_runner.RESET_TIMEOUT_S,
            state=numpy_to_rope_state(goal_true, rospy.Time.now()),
        )
    except (TimeoutError, rospy.ServiceException) as error:
        print(f"demo: /sim/reset failed: {error}", file=sys.stderr)
        return 1
    if not answer.success:
        print(f"demo: /sim/reset refused the goal rope: {answer.message}", file=sys.stderr)
        return 1
    goal_image = next_image(rospy.Time.now() + rospy.Duration(0.5))
    cv2.imwrite(str(out / "goal.png"), cv2.cvtColor(goal_image, cv2.COLOR_RGB2BGR))
    goal_points = goals.goal_from_image(
        str(out / "goal.png"), goals.default_checkpoint(), False, camera.workspace_m
    )
    (out / "goal.json").write_text(json.dumps({"points_m": goal_points.tolist()}) + "\n")
    error_cm = deviation(goal_points, goal_true) * 100
    print(
        f"demo: goal estimated from its image, {error_cm:.1f} cm from the rope laid",
        file=sys.stderr,
    )

    trial = subprocess.Popen(
        [sys.executable, "-m", *trial_arguments(out, args.start_seed, args.steps)]
    )
    # Ctrl-C or SIGTERM (start_stack passes a Ctrl-C on as SIGTERM): the trial clears the goal
    # and closes its bag, then the demo ends.
    stop = trial_runner.SignalForwarder()
    stop.run(trial)
    if stop.signal is not None:
        print(f"demo: interrupted; the trial's bag is {out}/trial.bag", file=sys.stderr)
        return 128 + stop.signal
    if not (out / "trial.bag").exists():
        print("demo: the trial recorded no bag", file=sys.stderr)
        return 1
    if subprocess.run([sys.executable, "-m", *analysis_arguments(out)]).returncode != 0:
        return 1
    contact_sheet(
        str(out / "trial.bag"), goal_image, goal_points, camera, str(out / "contact_sheet.png")
    )
    print(
        f"demo: wrote {out}/trial.bag, l_of_t.png, l_of_t.csv, contact_sheet.png", file=sys.stderr
    )
    return trial.returncode


if __name__ == "__main__":
    sys.exit(main())

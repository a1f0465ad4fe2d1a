"""One closed-loop trial on a running stack, recorded with rosbag: ``scripts/run_trial``.

    scripts/run_trial (--start-seed S | --start-state FILE) (--goal-seed G | --goal-state FILE)
                      --steps N --bag FILE
                      [--policy mppi|random_shooting|greedy] [--goal-tolerance-m M]
                      [--image-period S] [--timeout S]
                      [--quiet]

A trial resets the simulator to the rope of seed S (or to the state in FILE, JSON with
``points_m`` like a goal file), latches the goal on ``/rope/goal`` with
``/mppi_node/max_steps`` set to N (and ``/mppi_node/goal_tolerance_m`` to M when given), and
records until mppi_node reports REACHED or STOPPED (or the wall-clock timeout, or Ctrl-C or
SIGTERM); it then clears the goal, waits up to 2 s for mppi_node to say so (the arm stops), and
closes the bag, however it ended, before ROS shuts down. ``trial_analysis`` reads the bag."""

import argparse
import pathlib
import signal
import sys
import threading
import time

import numpy as np

from rope_bringup.trial_analysis import STATE_NAMES, TOPICS
from rope_common.conversions import rope_state_to_numpy
from rope_common.metrics import deviation


class TrialRecorder:
    """Subscribes the trial's topics and writes them into one bag (images every image_period_s
    of ROS time, the rest as they come); close() is safe to call more than once."""

    def __init__(self, path: str, image_period_s: float):
        import importlib  # noqa: PLC0415

        import rosbag  # noqa: PLC0415
        import rospy  # noqa: PLC0415

        self.bag = rosbag.Bag(path, "w")
        self.lock = threading.Lock()
        self.closed = False
        self.image_period = rospy.Duration(image_period_s)
        self.last_image = None
        self.subscribers = []
        for topic, (module, name) in TOPICS.items():
            cls = getattr(importlib.import_module(module), name)
            self.subscribers.append(
                rospy.Subscriber(topic, cls, self._write, callback_args=topic, queue_size=20)
            )

    def _write(self, msg, topic: str) -> None:
        import rospy  # noqa: PLC0415

        now = rospy.Time.now()
        if topic == "/camera/image_topdown":
            if self.last_image is not None and now - self.last_image < self.image_period:
                return
            self.last_image = now
        with self.lock:
            if not self.closed:
                self.bag.write(topic, msg, now if now.to_sec() > 0 else None)

    def close(self) -> None:
        for s in self.subscribers:
            s.unregister()
        with self.lock:
            if not self.closed:
                self.closed = True
                self.bag.close()


RESET_TIMEOUT_S = 30.0  # wall seconds for /sim/reset to answer (it settles the rope first)


def call_within(proxy, timeout_s: float, **request):
    """``proxy(**request)`` (a rospy.ServiceProxy), or TimeoutError after ``timeout_s`` of wall
    time: rospy's call blocks until the server answers, and a stopped server never does."""
    result: dict = {}

    def call() -> None:
        try:
            result["answer"] = proxy(**request)
        except Exception as error:  # noqa: BLE001 (handed to the caller's thread as it is)
            result["error"] = error

    worker = threading.Thread(target=call, daemon=True)
    worker.start()
    worker.join(timeout_s)
    if worker.is_alive():
        raise TimeoutError(f"{proxy.resolved_name} did not answer within {timeout_s:g} s")
    if "error" in result:
        raise result["error"]
    return result["answer"]


class SignalForwarder:
    """From its creation on, SIGTERM and SIGINT to this process are remembered (``signal``: the
    last that came, None while none has) and go on to the running ``child`` (a Popen of run_trial,
    which then clears the goal and closes its bag) as SIGTERM. Set ``child`` for each trial with
    ``run``: a signal that comes between two trials stops the one about to start at once."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self.child = None
        signal.signal(signal.SIGTERM, self._handle)
        signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, _frame) -> None:
        self.signal = signum
        if self.child is not None and self.child.poll() is None:
            self.child.send_signal(signal.SIGTERM)

    def run(self, child) -> int:
        """Waits for ``child``, forwarding the signals; its exit status."""
        self.child = child
        if self.signal is not None:  # came before the child was known
            child.send_signal(signal.SIGTERM)
        return child.wait()


def run_parser() -> argparse.ArgumentParser:
    """run_trial's arguments."""
    parser = argparse.ArgumentParser(prog="run_trial", description="one recorded closed-loop trial")
    start = parser.add_mutually_exclusive_group(required=True)
    start.add_argument("--start-seed", type=int)
    start.add_argument("--start-state", help="JSON file with points_m")
    goal = parser.add_mutually_exclusive_group(required=True)
    goal.add_argument("--goal-seed", type=int)
    goal.add_argument("--goal-state", help="JSON file with points_m")
    parser.add_argument("--steps", type=int, required=True, help="action budget")
    parser.add_argument("--bag", required=True)
    parser.add_argument("--image-period", type=float, default=1.0, help="ROS seconds per image")
    parser.add_argument("--timeout", type=float, default=1800.0, help="wall seconds")
    parser.add_argument(
        "--policy",
        choices=["mppi", "random_shooting", "greedy"],
        help="set /mppi_node/policy for this trial (default: leave it)",
    )
    parser.add_argument(
        "--goal-tolerance-m",
        type=float,
        help="set /mppi_node/goal_tolerance_m for this trial: done when the estimate is closer",
    )
    parser.add_argument("--quiet", action="store_true")
    return parser


def run_main(argv: list[str] | None = None) -> int:
    args = run_parser().parse_args(argv)
    if args.steps < 0:
        print(f"run_trial: --steps is {args.steps}, expected >= 0", file=sys.stderr)
        return 2
    if args.goal_tolerance_m is not None and not args.goal_tolerance_m >= 0:
        print(
            f"run_trial: --goal-tolerance-m is {args.goal_tolerance_m}, expected >= 0",
            file=sys.stderr,
        )
        return 2

    import rosgraph  # noqa: PLC0415
    import rospy  # noqa: PLC0415

    from rope_bringup import goals  # noqa: PLC0415
    from rope_common.conversions import numpy_to_rope_state  # noqa: PLC0415
    from rope_msgs.msg import PlannerStatus, RopeState  # noqa: PLC0415
    from rope_msgs.srv import ResetRope  # noqa: PLC0415

    try:
        start_points = (
            goals.points_from_json(
                pathlib.Path(args.start_state).read_text(), f"--start-state {args.start_state}"
            )
            if args.start_state
            else None
        )
        if args.goal_state:
            goal_points = goals.goal_from_state_file(args.goal_state)
        else:
            goal_points = goals.goal_from_seed(args.goal_seed)
    except goals.GoalError as error:
        print(f"run_trial: {error}", file=sys.stderr)
        return 1
    except OSError as error:
        print(f"run_trial: --start-state {args.start_state}: {error.strerror}", file=sys.stderr)
        return 1
    if not rosgraph.is_master_online():
        print(
            "run_trial: no ROS master answers; start the stack (scripts/start_stack)",
            file=sys.stderr,
        )
        return 1
    # Ctrl-C and SIGTERM end the trial here instead of shutting rospy down at once: a publisher
    # of a shut-down node drops its messages, and the goal-clearing one must reach mppi_node.
    stop = threading.Event()

    def on_signal(signum, _frame) -> None:
        print(f"run_trial: {signal.Signals(signum).name}: ending the trial", file=sys.stderr)
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    rospy.init_node("run_trial", anonymous=True, disable_signals=True)
    half_workspace = 0.5 * float(rospy.get_param("/workspace_m", 1.0))
    goal_name = args.goal_state or f"--goal-seed {args.goal_seed}"
    for name, points in ((goal_name, goal_points), (args.start_state, start_points)):
        if points is not None and float(np.abs(points).max()) > half_workspace:
            print(
                f"run_trial: {name} reaches {float(np.abs(points).max()):.3f} m from the table "
                f"centre, outside the workspace (half side {half_workspace:.3f} m, /workspace_m)",
                file=sys.stderr,
            )
            return 1
    try:
        rospy.wait_for_service("/sim/reset", timeout=30)
        reset_rope = rospy.ServiceProxy("/sim/reset", ResetRope)
        if start_points is not None:
            request = {"state": numpy_to_rope_state(start_points)}
        else:
            request = {"seed": args.start_seed}
        reset = call_within(reset_rope, RESET_TIMEOUT_S, **request)
    except (rospy.ROSException, rospy.ServiceException, TimeoutError) as error:
        print(f"run_trial: /sim/reset failed: {error}", file=sys.stderr)
        return 1
    if not reset.success:
        print(f"run_trial: /sim/reset refused: {reset.message}", file=sys.stderr)
        return 1
    pathlib.Path(args.bag).parent.mkdir(parents=True, exist_ok=True)
    recorder = TrialRecorder(args.bag, args.image_period)
    finished = threading.Event()
    outcome = {"state": None, "rejected": None}
    started = {"stamp": None}
    latest_true = {"points": None}

    def on_true(msg) -> None:
        latest_true["points"] = rope_state_to_numpy(msg)

    cleared = threading.Event()

    def on_status(msg) -> None:
        if started["stamp"] is None or msg.header.stamp < started["stamp"]:
            return
        if msg.state == PlannerStatus.IDLE and msg.message == "goal cleared":
            cleared.set()
        if (
            msg.state == PlannerStatus.PLANNING
            and not args.quiet
            and latest_true["points"] is not None
        ):
            l_true = deviation(latest_true["points"], goal_points)
            print(
                f"run_trial: step {msg.step:3d}  L_true {l_true * 100:6.2f} cm  "
                f"L_estimated {msg.average_deviation_m * 100:6.2f} cm  "
                f"(last plan {msg.planning_time_s:.2f} s)",
                file=sys.stderr,
                flush=True,
            )
        elif msg.state in (PlannerStatus.FAILED, PlannerStatus.STALE) and not args.quiet:
            print(
                f"run_trial: step {msg.step:3d}  {STATE_NAMES[msg.state]}: {msg.message}",
                file=sys.stderr,
                flush=True,
            )
        if msg.state in (PlannerStatus.REACHED, PlannerStatus.STOPPED):
            outcome["state"] = STATE_NAMES[msg.state]
            finished.set()
        elif msg.state == PlannerStatus.FAILED and msg.message.startswith("goal rejected"):
            outcome["rejected"] = msg.message  # the planner will not run this trial
            finished.set()

    goal_pub = rospy.Publisher("/rope/goal", RopeState, queue_size=1, latch=True)
    subs = [
        rospy.Subscriber("/mppi/status", PlannerStatus, on_status, queue_size=50),
        rospy.Subscriber("/rope/state_true", RopeState, on_true, queue_size=5),
    ]
    wall_start = time.monotonic()
    try:
        rospy.set_param("/mppi_node/max_steps", args.steps)
        if args.policy:
            rospy.set_param("/mppi_node/policy", args.policy)
        if args.goal_tolerance_m is not None:
            rospy.set_param("/mppi_node/goal_tolerance_m", args.goal_tolerance_m)
        # Let the estimators see the reset rope before the planner takes its first observation.
        stop.wait(1.0)
        started["stamp"] = rospy.Time.now()
        goal_pub.publish(numpy_to_rope_state(goal_points, started["stamp"]))
        print(
            f"run_trial: start {args.start_state or f'seed {args.start_seed}'}, goal "
            f"{args.goal_state or f'seed {args.goal_seed}'}, {args.steps} steps, bag {args.bag}",
            file=sys.stderr,
        )
        while not finished.is_set() and not stop.is_set() and not rospy.is_shutdown():
            if time.monotonic() - wall_start > args.timeout:
                print(f"run_trial: timed out after {args.timeout:.0f} s", file=sys.stderr)
                break
            finished.wait(0.2)
    finally:
        empty = RopeState()
        empty.header.frame_id = "table"
        empty.header.stamp = rospy.Time.now()
        goal_pub.publish(empty)  # no goal: the planner stops, and the arm with it
        # Until mppi_node says so (its status is recorded too), 2 s at most.
        if not finished.is_set() and not cleared.wait(2.0):
            print("run_trial: mppi_node did not confirm the cleared goal in 2 s", file=sys.stderr)
        elif finished.is_set():
            time.sleep(0.5)  # the latched message on its way before this node goes
        for s in subs:
            s.unregister()
        recorder.close()
        rospy.signal_shutdown("trial over")
    if stop.is_set():
        print(f"run_trial: interrupted; bag {args.bag} closed", file=sys.stderr)
        return 130
    if outcome["rejected"]:
        print(f"run_trial: mppi_node refused the goal: {outcome['rejected']}", file=sys.stderr)
    print(
        f"run_trial: {outcome['state'] or 'unfinished'} after "
        f"{time.monotonic() - wall_start:.0f} s; bag {args.bag}",
        file=sys.stderr,
    )
    return 0 if outcome["state"] else 1


if __name__ == "__main__":
    sys.exit(run_main())

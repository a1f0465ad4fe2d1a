"""The soak: the whole stack for a number of closed-loop actions with faults injected on a
schedule, run by ``scripts/soak`` as ``start_stack``'s command (not part of ``scripts/test``).

    scripts/soak [--actions N] [--out DIR] [--steps-per-trial T]

Trials run one after another (``run_trial``, each recorded into its own bag, on the experiment's
start and goal pairs) until N actions have been planned. Meanwhile, counted in actions planned
(``/mppi/plan``), faults are injected:

- ``kill_dynamics``: dynamics_server killed (SIGKILL) and started again;
- ``stop_sim``: sim_node stopped (SIGSTOP) for 15 s, then continued;
- ``silent_camera``: rectify_node stopped for 10 s, so no top-down image comes;
- and a malformed image (8 x 8 pixels) on ``/camera/image_topdown`` after every 50th frame.

After each fault the stack must be in a known state within a bound (``RECOVERY_S``): every node
answering, and a plan made (on ``/mppi/plan``) and executed after the fault ended. At the end
every node must answer (the malformed images dropped, not fatal) and every bag must be readable.
``DIR/soak.json`` holds the figures: faults injected and survived, actions planned, bags readable,
each node's peak memory (VmHWM), and the time taken. Exit 0 when every fault was survived, every
node answers and every bag is readable, else 1.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time
import xmlrpc.client

from rope_bringup import experiment

NODES = (
    "sim_node",
    "rectify_node",
    "perception_node",
    "refiner_node",
    "dynamics_server",
    "mppi_node",
)
# (after this many actions planned, fault)
SCHEDULE = (
    (15, "kill_dynamics"),
    (45, "stop_sim"),
    (75, "silent_camera"),
    (105, "kill_dynamics"),
    (135, "stop_sim"),
    (165, "silent_camera"),
)
RECOVERY_S = 180.0  # wall seconds for the loop to plan and execute again after a fault ends
BAD_IMAGE_EVERY = 50
STOP_SIM_S = 15.0
SILENT_CAMERA_S = 10.0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--actions", type=int, default=200, help="actions to plan (default 200)")
    p.add_argument("--out", required=True, help="folder for the bags, logs and soak.json")
    p.add_argument("--steps-per-trial", type=int, default=20)
    p.add_argument("--trial-timeout", type=float, default=900.0, help="wall seconds per trial")
    return p


def pid_of(node: str) -> int | None:
    import rosgraph  # noqa: PLC0415

    try:
        uri = rosgraph.Master("/soak").lookupNode(f"/{node}")
        code, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/soak")
    except (rosgraph.MasterError, OSError, xmlrpc.client.Error):
        return None
    return int(pid) if code == 1 else None


def peak_memory_mib(pid: int | None) -> float | None:
    """VmHWM, the peak resident memory, of a running process, MiB."""
    if pid is None:
        return None
    try:
        for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


class Soak:
    def __init__(self, args: argparse.Namespace) -> None:
        import rospy  # noqa: PLC0415
        from sensor_msgs.msg import Image  # noqa: PLC0415

        from rope_msgs.msg import ActionPlan, PlannerStatus  # noqa: PLC0415

        self.args = args
        self.out = pathlib.Path(args.out)
        (self.out / "trials").mkdir(parents=True, exist_ok=True)
        (self.out / "logs").mkdir(parents=True, exist_ok=True)
        self.lock = threading.Lock()
        self.plans = 0
        self.plan_times: list[float] = []  # wall time of each plan published
        self.frames = 0
        self.bad_images = 0
        self.statuses: list[tuple[float, int, str]] = []  # (wall time, state, message)
        self.faults: list[dict] = []
        self.peaks: dict[str, float] = {}
        self.restarted: list[subprocess.Popen] = []
        self.stopping = threading.Event()
        self.PlannerStatus = PlannerStatus
        self.image_pub = rospy.Publisher("/camera/image_topdown", Image, queue_size=2)
        rospy.Subscriber("/mppi/plan", ActionPlan, self.on_plan, queue_size=20)
        rospy.Subscriber("/mppi/status", PlannerStatus, self.on_status, queue_size=100)
        rospy.Subscriber("/camera/image_topdown", Image, self.on_image, queue_size=5)

    def on_plan(self, _msg) -> None:
        with self.lock:
            self.plans += 1
            self.plan_times.append(time.monotonic())

    def on_status(self, msg) -> None:
        with self.lock:
            self.statuses.append((time.monotonic(), msg.state, msg.message))

    def on_image(self, msg) -> None:
        from sensor_msgs.msg import Image  # noqa: PLC0415

        if msg.width == 8:  # one of ours
            return
        with self.lock:
            self.frames += 1
            due = self.frames % BAD_IMAGE_EVERY == 0
        if due:
            bad = Image(height=8, width=8, encoding="rgb8", step=24, data=bytes(8 * 8 * 3))
            bad.header = msg.header
            self.image_pub.publish(bad)
            with self.lock:
                self.bad_images += 1

    def planned(self) -> int:
        with self.lock:
            return self.plans

    def note_peaks(self) -> None:
        for node in NODES:
            peak = peak_memory_mib(pid_of(node))
            if peak is not None:
                self.peaks[node] = max(self.peaks.get(node, 0.0), peak)

    # The faults ----------------------------------------------------------------------------
    def inject(self, kind: str) -> None:
        began = time.monotonic()
        print(f"soak: fault {kind} after {self.planned()} actions planned", file=sys.stderr)
        self.note_peaks()
        ok = True
        detail = ""
        if kind == "kill_dynamics":
            pid = pid_of("dynamics_server")
            if pid is None:
                ok, detail = False, "no dynamics_server to kill"
            else:
                os.kill(pid, signal.SIGKILL)
                ok, detail = self.restart_dynamics()
        elif kind in ("stop_sim", "silent_camera"):
            node, seconds = (
                ("sim_node", STOP_SIM_S)
                if kind == "stop_sim"
                else ("rectify_node", SILENT_CAMERA_S)
            )
            pid = pid_of(node)
            if pid is None:
                ok, detail = False, f"no {node} to stop"
            else:
                os.kill(pid, signal.SIGSTOP)
                self.stopping.wait(seconds)
                os.kill(pid, signal.SIGCONT)
        ended = time.monotonic()
        recovered, how = (False, detail) if not ok else self.recovered_since(ended)
        self.faults.append(
            {
                "fault": kind,
                "after_actions_planned": self.planned(),
                "fault_s": round(ended - began, 1),
                "survived": recovered,
                "recovery_s": round(time.monotonic() - ended, 1),
                "how": how,
            }
        )
        print(
            f"soak: {kind}: {'survived' if recovered else 'NOT survived'} ({how})", file=sys.stderr
        )

    def restart_dynamics(self) -> tuple[bool, str]:
        import rosgraph  # noqa: PLC0415

        # The killed node stays registered until the master notices: wait until it is gone.
        deadline = time.monotonic() + 30
        while pid_of("dynamics_server") is not None and time.monotonic() < deadline:
            time.sleep(0.2)
        log = open(self.out / "logs" / f"dynamics_server_{len(self.restarted) + 1}.log", "w")  # noqa: SIM115
        proc = subprocess.Popen(
            ["rosrun", "rope_learning_py", "dynamics_server", "__name:=dynamics_server"],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.restarted.append(proc)
        # The killed node's service may still be registered: wait for the new node itself to
        # answer as well (whether its rollouts work, recovered_since then shows by a plan).
        master = rosgraph.Master("/soak")
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if self.child_answers(proc.pid) and service_registered(master, "/dynamics/rollout"):
                return True, "dynamics_server restarted"
            time.sleep(0.5)
        return False, "the restarted dynamics_server did not advertise /dynamics/rollout in 120 s"

    @staticmethod
    def child_answers(rosrun_pid: int) -> bool:
        """Whether the node rosrun started (rosrun's child, or rosrun itself after exec) answers."""
        pid = pid_of("dynamics_server")
        if pid is None:
            return False
        try:
            parent = int(pathlib.Path(f"/proc/{pid}/stat").read_text().split()[3])
        except (OSError, ValueError, IndexError):
            return False
        return pid == rosrun_pid or parent == rosrun_pid

    def recovered_since(self, since: float) -> tuple[bool, str]:
        """Every node answering and a plan made (published on /mppi/plan: its rollouts came
        back) and an action executed after ``since``."""
        deadline = since + RECOVERY_S
        while time.monotonic() < deadline:
            with self.lock:
                planned = any(t >= since for t in self.plan_times)
                executed = any(
                    t >= since and s == self.PlannerStatus.EXECUTING for t, s, _ in self.statuses
                )
            missing = [n for n in NODES if pid_of(n) is None]
            if planned and executed and not missing:
                return True, f"a plan made and executed {time.monotonic() - since:.1f} s after"
            time.sleep(0.5)
        missing = [n for n in NODES if pid_of(n) is None]
        return False, f"no plan within {RECOVERY_S:.0f} s" + (
            f"; not answering: {missing}" if missing else ""
        )

    def fault_loop(self) -> None:
        for at, kind in SCHEDULE:
            while self.planned() < at and not self.stopping.is_set():
                self.stopping.wait(0.5)
            if self.stopping.is_set():
                return
            self.inject(kind)

    # The trials ----------------------------------------------------------------------------
    def run(self) -> dict:
        began = time.monotonic()
        faults = threading.Thread(target=self.fault_loop, daemon=True)
        faults.start()
        trials = []
        pair = 0
        while self.planned() < self.args.actions:
            chosen = experiment.choose_pair(self.out, pair, 0, 0.1, "clear")
            bag = self.out / "trials" / f"soak_{pair:03d}.bag"
            command = [sys.executable, "-m", "rope_bringup.trial_runner"]
            command += ["--start-state", str(experiment.start_state_path(self.out, pair))]
            command += ["--goal-state", str(experiment.pair_path(self.out, pair))]
            command += ["--steps", str(self.args.steps_per_trial), "--bag", str(bag), "--quiet"]
            command += ["--timeout", str(self.args.trial_timeout)]
            print(
                f"soak: trial {pair} (start seed {chosen['start_seed']}); "
                f"{self.planned()}/{self.args.actions} actions planned",
                file=sys.stderr,
                flush=True,
            )
            code = subprocess.run(command).returncode
            trials.append({"pair": pair, "bag": str(bag), "returncode": code})
            pair += 1
            self.note_peaks()
        self.stopping.set()
        faults.join(timeout=RECOVERY_S + 60)
        self.note_peaks()
        readable = []
        for trial in trials:
            trial["readable"] = bag_readable(trial["bag"])
            readable.append(trial["readable"])
        answering = [n for n in NODES if pid_of(n) is not None]  # before the restarted go
        for proc in self.restarted:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
        injected = [f["fault"] for f in self.faults] + ["malformed_image"] * self.bad_images
        report = {
            "actions_planned": self.planned(),
            "trials": len(trials),
            "faults_injected": len(injected),
            "faults_scheduled_survived": sum(f["survived"] for f in self.faults),
            "faults_scheduled": len(self.faults),
            "malformed_images": self.bad_images,
            "nodes_answering_at_the_end": answering,
            "bags_readable": sum(readable),
            "bags": len(readable),
            "peak_memory_mib": {k: round(v, 1) for k, v in sorted(self.peaks.items())},
            "wall_minutes": round((time.monotonic() - began) / 60.0, 1),
            "faults": self.faults,
            "trial_runs": trials,
        }
        return report


def service_registered(master, name: str) -> bool:
    import rosgraph  # noqa: PLC0415

    try:
        return bool(master.lookupService(name))
    except rosgraph.MasterError:
        return False


def bag_readable(path: str) -> bool:
    import rosbag  # noqa: PLC0415

    try:
        with rosbag.Bag(path) as bag:
            bag.get_type_and_topic_info()
        return True
    except (OSError, rosbag.ROSBagException):
        return False


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.actions < 1 or args.steps_per_trial < 1:
        print("soak: --actions and --steps-per-trial must be at least 1", file=sys.stderr)
        return 2
    import rospy  # noqa: PLC0415

    rospy.init_node("soak", anonymous=True, disable_signals=True)
    soak = Soak(args)
    report = soak.run()
    path = pathlib.Path(args.out) / "soak.json"
    path.write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps({k: v for k, v in report.items() if k not in ("faults", "trial_runs")}))
    print(f"soak: wrote {path}", file=sys.stderr)
    ok = (
        report["faults_scheduled_survived"] == report["faults_scheduled"]
        and report["bags_readable"] == report["bags"]
        and len(report["nodes_answering_at_the_end"]) == len(NODES)
    )
    rospy.signal_shutdown("soak over")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

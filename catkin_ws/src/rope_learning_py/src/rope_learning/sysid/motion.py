"""Recorded rope motion for system identification: sequences of states with the action between
each state and the next, read from a dynamics dataset (HDF5) or from trial rosbags, and written as
the plain-text motion file panda_bullet_sim's ``replay_motion`` reads. An action of a trial can
carry the TCP path the arm took (``/executor/action``), which the replay then follows."""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field

import h5py
import numpy as np

from rope_common.dataset_files import check_action_nodes, check_dataset_file, check_states
from rope_common.time_series import nearest_in_time

POINTS = 65
WITHIN_S = 0.5  # a state belongs to an action's observation when stamped this near it


class MotionError(ValueError):
    """A recording that cannot be used; the text names the file and what is missing or wrong."""


@dataclass
class GripperPath:
    """The TCP's path of one executed action (rope_msgs/ExecutedAction), seconds and metres, and
    the interval between the observations before and after it (seconds on the path's clock): the
    replay covers that interval, as the rope moved through it, instead of settling."""

    time_s: np.ndarray  # (K,), increasing
    tcp_m: np.ndarray  # (K, 3), frame `table`
    grasp_time_s: float
    release_time_s: float
    from_s: float | None = None  # <= time_s[0]
    until_s: float | None = None  # >= time_s[-1]


@dataclass
class MotionSequence:
    rope_length_m: float
    states: np.ndarray  # (T + 1, 65, 2), metres
    nodes: np.ndarray  # (T,), 0..64
    deltas: np.ndarray  # (T, 2), metres
    paths: list[GripperPath | None] | None = None  # per action, or None: scripted drags

    @property
    def steps(self) -> int:
        return int(self.nodes.shape[0])


@dataclass
class Motion:
    sequences: list[MotionSequence]
    source: dict = field(default_factory=dict)  # where it came from, for the report

    @property
    def actions(self) -> int:
        return sum(s.steps for s in self.sequences)

    @property
    def path_actions(self) -> int:
        """Actions that carry the TCP path the arm took."""
        return sum(p is not None for s in self.sequences for p in (s.paths or []))

    def identity_deviation_m(self) -> float:
        """Mean point distance between consecutive recorded states: the deviation of a model that
        predicts no motion, for scale."""
        distances = [np.linalg.norm(s.states[1:] - s.states[:-1], axis=-1).mean() for s in self]
        weights = [s.steps for s in self]
        return float(np.average(distances, weights=weights))

    def __iter__(self):
        return iter(self.sequences)


def polyline_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def from_dynamics_h5(
    path: str | pathlib.Path, sequences: int | None = None, steps: int | None = None
) -> Motion:
    """The first ``sequences`` sequences (all by default) and their first ``steps`` actions of a
    ``generate_dataset --kind dynamics`` file."""
    path = pathlib.Path(path)
    try:
        check_dataset_file(path, "dynamics")
    except ValueError as error:
        raise MotionError(str(error)) from None
    with h5py.File(path, "r") as f:
        missing = [n for n in ("states", "action_node", "action_delta") if n not in f]
        if missing:
            raise MotionError(f"{path}: no {', '.join(missing)} (is it a --kind dynamics file?)")
        n_all, t_all = f["action_node"].shape
        n = n_all if sequences is None else sequences
        t = t_all if steps is None else steps
        if not 1 <= n <= n_all:
            raise MotionError(f"{path}: --sequences is {n}, the file has 1 to {n_all}")
        if not 1 <= t <= t_all:
            raise MotionError(f"{path}: --steps is {t}, the file's sequences have 1 to {t_all}")
        states = np.asarray(f["states"][:n, : t + 1], dtype=np.float64)
        nodes = np.asarray(f["action_node"][:n, :t], dtype=np.int64)
        deltas = np.asarray(f["action_delta"][:n, :t], dtype=np.float64)
        lengths = (
            np.asarray(f["rope_length_m"][:n], dtype=np.float64)
            if "rope_length_m" in f
            else np.array([polyline_length(s[0]) for s in states])
        )
        seed = f.attrs.get("seed")
    if states.shape[2:] != (POINTS, 2):
        raise MotionError(f"{path}: states are {states.shape}, expected (N, T + 1, 65, 2)")
    check_states(path, "states", states)
    check_states(path, "action_delta", deltas)
    check_action_nodes(path, nodes)
    return Motion(
        [MotionSequence(float(lengths[i]), states[i], nodes[i], deltas[i]) for i in range(n)],
        {
            "kind": "dynamics_h5",
            "path": str(path),
            "sequences": n,
            "steps": t,
            "seed": None if seed is None else int(seed),
        },
    )


#: What a trial bag must hold (besides the states topic).
BAG_TOPICS = ("/mppi/plan", "/mppi/status")
STATE_TOPICS = {"true": "/rope/state_true", "estimated": "/rope/state"}
PATH_TOPIC = "/executor/action"
#: How a bag's actions are replayed: along the recorded TCP paths where the bag has them
#: (``auto``), only so (``path``: every action must have one), or as scripted drags.
REPLAY_MODES = ("auto", "path", "scripted")


def from_bags(
    paths: list[str], states: str = "true", chunk: int = 10, replay: str = "auto"
) -> Motion:
    """The executed actions of trials recorded by ``run_trial``, with the states before and
    after each (``states``: ``true``, /rope/state_true, or ``estimated``, /rope/state, at the
    stamps of the observations the planner used). An action counts when the next plan (or the
    trial's end) comes one executed action later; runs of consecutive actions are cut into
    sequences of ``chunk`` actions (a shorter rest is kept as its own sequence). With true states
    and estimates in the bag, the grasped node is the true rope's point nearest the estimate's
    point the arm went to, as the gripper grasps the node nearest it. ``replay`` (REPLAY_MODES):
    whether each action carries the TCP path the arm took (/executor/action, matched by its
    step and its stamp between the two observations)."""
    import rosbag  # noqa: PLC0415 (ROS Python, only for bags)

    from rope_common.conversions import rope_state_to_numpy  # noqa: PLC0415
    from rope_msgs.msg import PlannerStatus  # noqa: PLC0415

    if states not in STATE_TOPICS:
        raise MotionError(f"states is '{states}', expected one of {sorted(STATE_TOPICS)}")
    if replay not in REPLAY_MODES:
        raise MotionError(f"replay is '{replay}', expected one of {', '.join(REPLAY_MODES)}")
    state_topic = STATE_TOPICS[states]
    sequences: list[MotionSequence] = []
    source = {
        "kind": "rosbag",
        "paths": list(paths),
        "states": state_topic,
        "skipped": 0,
        "replay": replay,
    }
    for path in paths:
        try:
            bag = rosbag.Bag(path)
        except (OSError, rosbag.ROSBagException) as error:
            raise MotionError(f"{path}: cannot be read as a rosbag: {error}") from None
        with bag:
            present = set(bag.get_type_and_topic_info().topics)
            needed = (*BAG_TOPICS, state_topic, *([PATH_TOPIC] if replay == "path" else []))
            missing = [t for t in needed if t not in present]
            if missing:
                raise MotionError(
                    f"{path}: the bag has no {', '.join(missing)} (recorded topics: "
                    f"{', '.join(sorted(present)) or 'none'}); identify_sim_params needs "
                    f"{', '.join(needed)}"
                    + (
                        " (--replay path; a bag recorded before mppi_node published it: "
                        "--replay scripted)"
                        if PATH_TOPIC in missing
                        else ""
                    )
                )
            series: dict[str, list[tuple[float, np.ndarray]]] = {"true": [], "estimated": []}
            events = []
            executed: dict[int, list] = {}  # step -> ExecutedAction messages
            for topic, msg, received in bag.read_messages(
                topics=[*BAG_TOPICS, *STATE_TOPICS.values(), PATH_TOPIC]
            ):
                if topic == PATH_TOPIC:
                    if replay != "scripted":
                        executed.setdefault(int(msg.step), []).append(msg)
                elif topic == "/rope/state_true":
                    series["true"].append((msg.header.stamp.to_sec(), rope_state_to_numpy(msg)))
                elif topic == "/rope/state":
                    series["estimated"].append(
                        (msg.header.stamp.to_sec(), rope_state_to_numpy(msg))
                    )
                else:
                    events.append((received.to_sec(), topic, msg))
        stamped = [(t, (t, x)) for t, x in series[states]]  # each state with its own stamp
        # (stamp of the observation, executed actions so far, the plan or None for the end)
        marks: list[tuple[float, int, object]] = []
        step = 0
        for _, topic, msg in sorted(events, key=lambda e: e[0]):
            if topic == "/mppi/status":
                step = int(msg.step)
                if msg.state in (PlannerStatus.REACHED, PlannerStatus.STOPPED):  # the trial's end
                    marks.append((msg.header.stamp.to_sec(), step, None))
            elif msg.actions:
                marks.append((msg.header.stamp.to_sec(), step, msg))
        run: list[tuple[np.ndarray, int, np.ndarray, np.ndarray]] = []

        for (stamp, step_at, plan), (next_stamp, next_step, _) in zip(
            marks, marks[1:], strict=False
        ):
            if plan is None:
                continue
            if next_step != step_at + 1:
                source["skipped"] += 1  # failed (0 executed) or several actions per plan
                sequences.extend(_cut(run, chunk))
                continue
            observed = nearest_in_time(stamped, stamp, WITHIN_S)
            next_observed = nearest_in_time(stamped, next_stamp, WITHIN_S)
            if observed is None or next_observed is None:
                source["skipped"] += 1
                sequences.extend(_cut(run, chunk))
                continue
            (before_s, before), (after_s, after) = observed, next_observed
            action = plan.actions[0]
            node = int(action.grasp_node)
            if states == "true":
                estimate = nearest_in_time(series["estimated"], stamp, WITHIN_S)
                if estimate is not None:
                    node = int(np.argmin(np.linalg.norm(before - estimate[node], axis=1)))
            delta = np.array([action.displacement_x_m, action.displacement_y_m])
            path = None
            if replay != "scripted":
                path = _executed_path(executed.get(step_at, []), before_s, after_s)
                if path is None and replay == "path":
                    source["skipped"] += 1  # executed, but its path is not in the bag
                    sequences.extend(_cut(run, chunk))
                    continue
            if run and not np.array_equal(run[-1][3], before):
                sequences.extend(_cut(run, chunk))
            run.append((before, node, delta, after, path))
        sequences.extend(_cut(run, chunk))
    if not sequences:
        raise MotionError(
            f"{', '.join(paths)}: no executed action with a state before and after it "
            f"({source['skipped']} skipped)"
        )
    motion = Motion(sequences, source)
    source["path_actions"] = motion.path_actions
    return motion


def _executed_path(messages: list, observed_s: float, next_observed_s: float) -> GripperPath | None:
    """The TCP path of the ExecutedAction among ``messages`` (one step's) that ran between the
    observations stamped ``observed_s`` and ``next_observed_s``, in seconds from its start, with
    that interval; None when there is none."""
    for msg in messages:
        start = msg.header.stamp.to_sec()
        time_s = np.asarray(msg.time_s, dtype=np.float64)
        if len(time_s) and observed_s <= start and start + time_s[-1] <= next_observed_s:
            return GripperPath(
                time_s,
                np.array([[p.x, p.y, p.z] for p in msg.tcp_m], dtype=np.float64).reshape(-1, 3),
                float(msg.grasp_time_s),
                float(msg.release_time_s),
                observed_s - start,
                next_observed_s - start,
            )
    return None


def _cut(run: list, chunk: int) -> list[MotionSequence]:
    """Consecutive (before, node, delta, after, path) transitions as sequences of ``chunk``
    actions (a shorter rest as its own); empties ``run``."""
    sequences = []
    for first in range(0, len(run), chunk):
        piece = run[first : first + chunk]
        before = [p[0] for p in piece]
        after = piece[-1][3]
        lengths = [polyline_length(s) for s in (*before, after)]
        sequences.append(
            MotionSequence(
                float(np.median(lengths)),
                np.stack([*before, after]),
                np.array([p[1] for p in piece], dtype=np.int64),
                np.stack([p[2] for p in piece]),
                [p[4] for p in piece] if any(p[4] is not None for p in piece) else None,
            )
        )
    run.clear()
    return sequences


def with_smooth_noise(motion: Motion, sigma_m: float, seed: int) -> Motion:
    """The motion with every state moved by smooth noise, a stand-in for an estimator's error
    (centimetres, correlated along the rope): per state a random shift plus three random sine
    modes along the rope, scaled to an RMS of ``sigma_m`` per point. Actions are unchanged."""
    if not (sigma_m >= 0 and math.isfinite(sigma_m)):
        raise MotionError(f"state noise is {sigma_m} m, expected >= 0")
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, POINTS)[:, None]
    noisy = []
    for seq in motion:
        states = seq.states.copy()
        for t in range(states.shape[0]):
            field_m = rng.normal(size=(1, 2)) + sum(
                rng.normal(size=(1, 2)) * np.sin(math.pi * k * s + rng.uniform(0, 2 * math.pi))
                for k in (1, 2, 3)
            )
            rms = math.sqrt(float((field_m**2).sum(axis=1).mean()))
            states[t] += field_m * (sigma_m / rms if rms > 0 else 0.0)
        noisy.append(MotionSequence(seq.rope_length_m, states, seq.nodes, seq.deltas, seq.paths))
    return Motion(noisy, {**motion.source, "state_noise_m": sigma_m, "noise_seed": seed})


def write_motion(motion: Motion, path: str | pathlib.Path) -> None:
    """The plain-text motion file (panda_bullet_sim/motion_replay.h) at ``path``: version 2,
    with the gripper paths, where any action has one."""
    lines = [f"rope_motion {2 if motion.path_actions else 1}"]
    for seq in motion:
        lines.append(f"sequence {seq.steps} {seq.rope_length_m!r}")
        lines.extend(" ".join(repr(float(v)) for v in state.ravel()) for state in seq.states)
        paths = seq.paths or [None] * seq.steps
        for n, d, p in zip(seq.nodes, seq.deltas, paths, strict=True):
            action = f"{int(n)} {float(d[0])!r} {float(d[1])!r}"
            if p is None:
                lines.append(action)
                continue
            interval = f" {float(p.from_s)!r} {float(p.until_s)!r}" if p.from_s is not None else ""
            lines.append(
                f"path {action} {len(p.time_s)} {float(p.grasp_time_s)!r} "
                f"{float(p.release_time_s)!r}{interval}"
            )
            lines.extend(
                f"{float(t)!r} {float(x)!r} {float(y)!r} {float(z)!r}"
                for t, (x, y, z) in zip(p.time_s, p.tcp_m, strict=True)
            )
    pathlib.Path(path).write_text("\n".join(lines) + "\n")

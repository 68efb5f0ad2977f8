"""modquad-inspect: what a rosbag2 bag of a modquad flight holds, and how well it tracked.

    modquad-inspect BAG [--topic-list] [--json] [--plot FILE.png] [--recover]

Prints per-topic counts, the rate and span of the message stamps (sim time in a simulated
run) and of the receive times (the recorder's clock: wall time unless it ran with
use_sim_time, so a lockstep run faster than real time has a receive rate above its stamp
rate), the structure(s) from
/flight_structure (n, fitness, structure_id), the tracking metrics of the ground-truth pose
(/ground_truth/odom, else /odom, said so) against /reference (zero-order hold by stamp,
:mod:`.metrics`) and, from /module_states, the thrust energy index sum ||T||^2 and the thrust
saturation. Without /reference it reports state statistics only and says so. Reads bags with
rosbags only (no rclpy). A missing, non-bag or corrupt path: one line on stderr, exit 1.

A bag whose recorder was killed (MCAP without footer, metadata.yaml stale or missing) is read
through :mod:`.bag_recovery`: into a temporary copy by default (the bag is left as it is), or
repaired in place with ``--recover`` (like ``ros2 bag reindex``, which also rebuilds the
metadata.yaml of a closed bag whatever it holds, and rewrites a damaged MCAP from its intact
records); the report says how many messages were recovered, how many bytes of torn tail and how
many corrupt chunks were dropped. A damaged metadata.yaml is refused in one line (it is read
bounded and without blocking, as every bag file is: a FIFO or a device is refused).
"""

from __future__ import annotations

import argparse
from dataclasses import asdict
import json
import math
import os
from pathlib import Path
import sys
import tempfile

import numpy as np
from rosbags.highlevel import AnyReader

from modquad_common.cli_types import BoundedArgumentParser, finite_float
from modquad_common.errors import ModquadError

from .bag_io import (
    actuator_segments,
    bag_summary,
    BagError,
    BagSummary,
    odometry_series,
    open_bag,
    PoseSeries,
    read_topic,
    reference_series,
    structures,
)
from .bag_recovery import needs_recovery, recover_bag, Recovery
from .metrics import MetricsError, thrust_metrics, time_base, tracking_errors, tracking_metrics

PROG = "modquad-inspect"


def build_parser() -> argparse.ArgumentParser:
    parser = BoundedArgumentParser(
        prog=PROG,
        description="Inspect a rosbag2 bag of a modquad flight (topics, structure, tracking).",
    )
    parser.add_argument("bag", help="bag directory (or one .mcap / .db3 file)")
    parser.add_argument(
        "--topic-list", action="store_true", help="only list the topics (name, type, count)"
    )
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object instead of text"
    )
    parser.add_argument(
        "--plot",
        metavar="FILE.png",
        help="also save a figure: position vs reference, errors, thrust",
    )
    parser.add_argument(
        "--pose-topic",
        default="/ground_truth/odom",
        help="state (default /ground_truth/odom; /odom when absent)",
    )
    parser.add_argument(
        "--reference-topic",
        default="/reference",
        help="setpoints (trajectory_msgs/MultiDOFJointTrajectory)",
    )
    parser.add_argument(
        "--states-topic",
        default="/module_states",
        help="applied actuator states (modquad_msgs/ModuleStateArray)",
    )
    parser.add_argument(
        "--structure-topic", default="/flight_structure", help="modquad_msgs/FlightStructure"
    )
    parser.add_argument(
        "--recover",
        action="store_true",
        help="repair the bag in place: close or rewrite its MCAP with every intact record, "
        "rebuild metadata.yaml from it",
    )
    parser.add_argument(
        "--max-age",
        type=finite_float,
        default=0.5,
        help="s; a setpoint older than this at a state stamp is not compared",
    )
    return parser


# ---------------------------------------------------------------------------------- analysis
def state_statistics(pose: PoseSeries) -> dict:
    """Time base, position mean/min/max per axis (m), max speed (m/s), max tilt (rad: angle of
    the body z axis from world z) of a pose series.
    """
    x, y = pose.quaternions[:, 0], pose.quaternions[:, 1]
    norm2 = np.sum(pose.quaternions**2, axis=1)
    tilt = np.arccos(np.clip(1.0 - 2.0 * (x**2 + y**2) / norm2, -1.0, 1.0))
    return {
        "time": asdict(time_base(pose.stamps)),
        "position_mean": pose.positions.mean(axis=0).tolist(),
        "position_min": pose.positions.min(axis=0).tolist(),
        "position_max": pose.positions.max(axis=0).tolist(),
        "max_speed": float(np.linalg.norm(pose.velocities, axis=1).max()),
        "max_tilt": float(tilt.max()),
    }


def analyse(reader: AnyReader, path: str, args: argparse.Namespace) -> tuple[dict, dict]:
    """(report, arrays for the plot)."""
    summary = bag_summary(reader, path)
    report: dict = {"bag": _summary_dict(summary), "notes": []}
    arrays: dict = {}
    notes = report["notes"]

    infos = (
        structures(read_topic(reader, args.structure_topic))
        if summary.topic(args.structure_topic)
        else []
    )
    report["structures"] = [
        {k: v for k, v in asdict(s).items() if k not in ("max_thrusts", "module_ids")}
        | {"max_thrust_total": float(s.max_thrusts.sum())}
        for s in infos
    ]
    if not infos:
        notes.append(f"no {args.structure_topic}: structure unknown, no saturation figures")

    pose_topic = args.pose_topic
    if not (pose_summary := summary.topic(pose_topic)) or pose_summary.count == 0:
        fallback = "/odom"
        if (
            pose_topic == "/ground_truth/odom"
            and (odom_summary := summary.topic(fallback))
            and odom_summary.count
        ):
            notes.append("no /ground_truth/odom: using /odom (measured, with noise)")
            pose_topic = fallback
        else:
            pose_topic = None
            notes.append(f"no {args.pose_topic}: no state to report")
    report["pose_topic"] = pose_topic
    report["tracking"] = None
    report["state_statistics"] = None
    if pose_topic:
        pose = odometry_series(read_topic(reader, pose_topic))
        arrays["pose"] = pose
        report["state_statistics"] = state_statistics(pose)
        ref_topic = summary.topic(args.reference_topic)
        reference, skipped = (
            reference_series(read_topic(reader, args.reference_topic)) if ref_topic else (None, 0)
        )
        if skipped:
            notes.append(
                f"{skipped} {args.reference_topic} messages without a point/transform skipped"
            )
        if reference is None or reference.size == 0:
            notes.append(f"no {args.reference_topic}: state statistics only, no tracking errors")
        else:
            arrays["reference"] = reference
            try:
                tracking = tracking_metrics(
                    pose.stamps,
                    pose.positions,
                    pose.quaternions,
                    reference.stamps,
                    reference.positions,
                    reference.quaternions,
                    args.max_age,
                )
                report["tracking"] = asdict(tracking) | {
                    "reference_topic": args.reference_topic,
                    "max_age": args.max_age,
                }
                arrays["errors"] = tracking_errors(
                    pose.stamps,
                    pose.positions,
                    pose.quaternions,
                    reference.stamps,
                    reference.positions,
                    reference.quaternions,
                    args.max_age,
                )
            except MetricsError as error:
                notes.append(f"no tracking errors: {error}")

    report["thrust"] = []
    segments = (
        actuator_segments(read_topic(reader, args.states_topic))
        if summary.topic(args.states_topic)
        else []
    )
    if not segments:
        notes.append(f"no {args.states_topic}: no thrust figures")
    by_id = {s.structure_id: s for s in infos}
    for segment in segments:
        info = by_id.get(segment.structure_id)
        limits = (
            info.max_thrusts if info is not None and info.n == segment.thrust.shape[1] else None
        )
        if limits is None and infos:
            notes.append(
                f"structure {segment.structure_id!r} of {args.states_topic} "
                f"not on {args.structure_topic}: no saturation figures"
            )
        metrics = thrust_metrics(segment.stamps, segment.thrust, limits)
        report["thrust"].append(
            {"structure_id": segment.structure_id, "n": int(segment.thrust.shape[1])}
            | asdict(metrics)
        )
    arrays["segments"] = segments
    if segments:
        report["thrust_energy_index_total"] = float(
            sum(t["energy_index"] for t in report["thrust"])
        )
    return report, arrays


def _summary_dict(summary: BagSummary) -> dict:
    return {
        "path": str(summary.path),
        "storage": summary.storage,
        "start_ns": summary.start_ns,
        "end_ns": summary.end_ns,
        "duration": summary.duration,
        "message_count": summary.message_count,
        "topics": [asdict(t) for t in summary.topics],
    }


# ---------------------------------------------------------------------------------- output
def _json_safe(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def topic_table(topics: list[dict]) -> list[str]:
    width = max([len(t["name"]) for t in topics] + [5])
    twidth = max([len(t["msgtype"]) for t in topics] + [4])
    """Per topic: count; rate and span of the stamps (sim time in a simulated run; "-" for a
    type without a header); rate and span of the receive times (the recorder's clock)."""
    head = f"  {'topic':<{width}}  {'type':<{twidth}}  {'count':>7}"
    lines = [
        f"{head}  {'stamp Hz':>9}  {'stamp s':>9}  {'receive Hz':>10}  {'receive s':>9}",
        f"  {'':<{width}}  {'':<{twidth}}  {'':>7}"
        f"  {'(header stamps)':>20}  {'(recorder clock)':>21}",
    ]
    for t in topics:
        if t["stamped"]:
            stamp = f"{t['stamp_rate']:>9.2f}  {t['stamp_duration']:>9.3f}"
        else:
            stamp = f"{'-':>9}  {'-':>9}"
        lines.append(
            f"  {t['name']:<{width}}  {t['msgtype']:<{twidth}}  {t['count']:>7}  {stamp}"
            f"  {t['receive_rate']:>10.2f}  {t['duration']:>9.3f}"
        )
    return lines


def text_report(report: dict) -> str:
    bag = report["bag"]
    lines = [
        f"bag: {bag['path']} ({bag['storage']}), "
        f"{bag['message_count']} messages over {bag['duration']:.3f} s",
        *topic_table(bag["topics"]),
    ]
    for s in report["structures"]:
        lines.append(
            f"structure {s['structure_id']!r}: n = {s['n']}, fitness {s['fitness']:.6g}, "
            f"{'over-actuated' if s['over_actuated'] else 'UNDER-actuated'}, "
            f"mass {s['total_mass']:.3f} kg, "
            f"hover margin {s['hover_thrust_margin']:.3f} N, "
            f"method {s['method'] or '-'}, seed {s['seed']}"
        )
    tracking = report["tracking"]
    if tracking:
        t = tracking["time"]
        lines += [
            f"tracking ({report['pose_topic']} vs {tracking['reference_topic']}, "
            f"{t['samples']} samples over "
            f"{t['duration']:.3f} s at {t['sample_rate']:.2f} Hz, "
            f"{tracking['unmatched']} without a current setpoint):",
            f"  position RMS error  {tracking['position_rms']:.6g} m   "
            f"(max {tracking['position_max']:.6g} m)",
            f"  attitude RMS error  {tracking['attitude_rms']:.6g} rad "
            f"(max {tracking['attitude_max']:.6g} rad)",
        ]
    stats = report["state_statistics"]
    if stats:
        t = stats["time"]
        fmt = lambda v: "(" + ", ".join(f"{x:.4g}" for x in v) + ")"  # noqa: E731
        lines += [
            f"state ({report['pose_topic']}, {t['samples']} samples over "
            f"{t['duration']:.3f} s at {t['sample_rate']:.2f} Hz):",
            f"  position mean {fmt(stats['position_mean'])} m, "
            f"min {fmt(stats['position_min'])} m, max {fmt(stats['position_max'])} m",
            f"  max speed {stats['max_speed']:.4g} m/s, max tilt {stats['max_tilt']:.4g} rad",
        ]
    for th in report["thrust"]:
        t = th["time"]
        saturation = (
            f"max thrust fraction {th['max_fraction']:.4g}, "
            f"saturated in {th['saturated_samples']} of {t['samples']} samples"
            if th["max_fraction"] is not None and math.isfinite(th["max_fraction"])
            else "max thrust unknown"
        )
        lines += [
            f"thrust (structure {th['structure_id']!r}, n = {th['n']}, "
            f"{t['samples']} samples over {t['duration']:.3f} s at {t['sample_rate']:.2f} Hz):",
            f"  energy index sum ||T||^2 {th['energy_index']:.6g} N^2 "
            f"(mean {th['mean_squared_thrust']:.6g} N^2 per sample)",
            f"  {saturation}",
        ]
    lines += [f"note: {n}" for n in report["notes"]]
    if report.get("recovery"):
        lines.append(f"recovery: {report['recovery']['description']}")
    return "\n".join(lines)


def save_plot(path: str, arrays: dict, report: dict) -> None:
    """Figure: position and setpoint per axis; position and attitude errors.

    Also sum ||T||^2 per sample.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pose = arrays.get("pose")
    if pose is None and not arrays.get("segments"):
        raise BagError("nothing to plot: no pose and no module states in the bag")
    firsts = [int(s.stamps[0]) for s in arrays.get("segments", [])] + (
        [int(pose.stamps[0])] if pose is not None else []
    )
    t0 = min(firsts)
    seconds = lambda t: (t - t0) * 1e-9  # noqa: E731
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    if pose is not None:
        ref = arrays.get("reference")
        for k, (axis, colour) in enumerate(
            zip("xyz", ("tab:red", "tab:green", "tab:blue"), strict=True)
        ):
            axes[0].plot(seconds(pose.stamps), pose.positions[:, k], color=colour, label=f"{axis}")
            if ref is not None:
                axes[0].step(
                    seconds(ref.stamps),
                    ref.positions[:, k],
                    where="post",
                    color=colour,
                    linestyle="--",
                    label=f"{axis} ref",
                )
        axes[0].set_ylabel("position, m")
        axes[0].legend(ncol=6, fontsize="small")
    if "errors" in arrays and pose is not None:
        matched, pos_err, att_err = arrays["errors"]
        axes[1].plot(
            seconds(pose.stamps[matched]), pos_err, color="tab:purple", label="position error, m"
        )
        twin = axes[1].twinx()
        twin.plot(
            seconds(pose.stamps[matched]), att_err, color="tab:orange", label="attitude error, rad"
        )
        axes[1].set_ylabel("position error, m")
        twin.set_ylabel("attitude error, rad")
        axes[1].legend(handles=axes[1].get_lines() + twin.get_lines(), fontsize="small")
    else:
        axes[1].text(
            0.5,
            0.5,
            "no reference: no tracking errors",
            ha="center",
            va="center",
            transform=axes[1].transAxes,
        )
    for segment in arrays.get("segments", []):
        axes[2].plot(
            seconds(segment.stamps),
            np.sum(segment.thrust**2, axis=1),
            label=f"{segment.structure_id}",
        )
    axes[2].set_ylabel("||T||^2, N^2")
    axes[2].set_xlabel("time, s (stamps)")
    fig.suptitle(Path(report["bag"]["path"]).name)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=100)
    except OSError as error:
        raise BagError(f"cannot write plot {path}: {error.strerror or error}") from None
    finally:
        plt.close(fig)


def recovery_dict(recovery: Recovery, in_place: bool) -> dict:
    """The ``recovery`` entry of the report."""
    return {
        "description": recovery.describe()
        + (
            ""
            if in_place or not recovery.repaired
            else "; the bag itself is unchanged (--recover repairs it)"
        ),
        "repaired_files": list(recovery.repaired),
        "in_place": in_place,
        "messages": recovery.messages,
        "first_ns": recovery.first_ns,
        "last_ns": recovery.last_ns,
        "dropped_bytes": recovery.dropped_bytes,
        "corrupt_chunks": recovery.corrupt_chunks,
        "corrupt_chunk_messages": recovery.corrupt_chunk_messages,
        "bad_messages": recovery.bad_messages,
        "skipped_bytes": recovery.skipped_bytes,
        "rewritten": recovery.rewritten,
        "kept_original": str(recovery.kept_original) if recovery.kept_original else None,
        "metadata_rebuilt": recovery.metadata_rebuilt,
        "listed_before": recovery.listed_before,
        "topic_counts": recovery.topic_counts,
    }


def _report(bag: str, args: argparse.Namespace, recovery: dict | None) -> int:
    with open_bag(bag) as reader:
        if args.topic_list:
            summary = bag_summary(reader, bag)
            topics = [asdict(t) for t in summary.topics]
            if args.json:
                document = {"bag": args.bag, "topics": topics, "recovery": recovery}
                print(json.dumps(_json_safe(document), indent=2, default=str))
            else:
                lines = topic_table(topics)
                if recovery:
                    lines.append(f"recovery: {recovery['description']}")
                print("\n".join(lines))
            return 0
        report, arrays = analyse(reader, bag, args)
    report["bag"]["path"] = args.bag
    report["recovery"] = recovery
    if args.plot:
        save_plot(args.plot, arrays, report)
        report["plot"] = args.plot
    if args.json:
        print(json.dumps(_json_safe(report), indent=2, default=str))
    else:
        print(text_report(report) + (f"\nplot: {args.plot}" if args.plot else ""))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.max_age >= 0:
        parser.error(f"--max-age must be >= 0 s, got {args.max_age}")
    try:
        bag = Path(args.bag)
        if args.recover:  # like ros2 bag reindex: metadata.yaml rebuilt whatever it holds
            recovery = recover_bag(bag)
            return _report(args.bag, args, recovery_dict(recovery, in_place=True))
        if os.path.lexists(bag) and needs_recovery(bag):
            with tempfile.TemporaryDirectory(prefix="modquad-inspect-") as work:
                recovery = recover_bag(bag, Path(work) / (bag.stem if bag.is_file() else bag.name))
                return _report(str(recovery.bag), args, recovery_dict(recovery, in_place=False))
        return _report(args.bag, args, None)
    except ModquadError as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # output piped into e.g. head
        sys.stdout = open(os.devnull, "w")
    except OSError as error:  # e.g. a bag that cannot be repaired in place (read-only)
        print(f"{PROG}: error: {args.bag}: {error.strerror or error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

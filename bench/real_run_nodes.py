"""The real run through the nodes: CSV -> MCAP of a car's sensor topics -> replay -> estimator ->
monitor -> recorder, and what they report (docs/real_run.md, "Monitoring the run through the
nodes").

    source install/setup.bash
    vehstab identify ... --out car.yaml            # docs/real_run.md
    vehstab precompute --config car.yaml --out car.vsr
    python3 bench/real_run_nodes.py RUN.csv --config car.yaml --region car.vsr --out DIR

1. The CSV's rows become ``nav_msgs/Odometry`` on ``/odom`` (twist.linear.x = V_x),
   ``sensor_msgs/Imu`` on ``/imu`` (angular_velocity.z = r, linear_acceleration.y = a_y,
   linear_acceleration.x = a_x) and
   ``std_msgs/Float64`` on ``/steering_angle`` (delta), each at the row's time
   (``DIR/sensors.mcap``; the measured beta is not in it), and the identified preset's friction
   (the level the run reached) as a constant ``std_msgs/Float64`` on ``/road_friction``, the
   estimator's friction input (``--unknown-friction``: none, and the monitor takes its worst
   case).
2. The ``estimator`` (profile ``odometry+imu`` without its lateral velocity input; model and
   tuned filter settings from ``--config``) and ``monitor`` (on the estimator's VehicleState,
   region ``--region``) run as processes (``python -m vehstab_ros.NODE`` with this interpreter,
   so the vehstab_ros and vehstab_core on the path run; ROS sourced), a ``recorder`` records
   their outputs, and ``replay`` plays the MCAP at ``--rate`` times real time.
3. The recorded states are joined with the CSV's measured beta by stamp: RMS and max error, the
   fraction within 1 and 2 sigma (whole run and the held-out 300-425 s), and the monitor's levels
   (overall and in the hardest corners). Printed and written to
   ``bench/results/real_run_nodes.json``.
4. ``--figures IMG_DIR``: the operating points (V_x, delta) over the identified region and beta,
   level and basin distance over time (PNG); ``--rerun``: the recording as a rerun file
   ``DIR/real_run_nodes.rrd`` (``vehstab rerun`` with the region's overlays);
   ``--from-recording MCAP`` redoes 3-4 from an earlier run without starting the nodes.

The data are read from the path given (never copied into the repository).
"""
from __future__ import annotations

import argparse
import json
import math
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results" / "real_run_nodes.json"
CORNERS = ((317.0, 324.0), (338.0, 342.0), (350.0, 360.0))
"""The run's hardest corners [s] (docs/real_run.md)."""
HELD_OUT = (300.0, 425.0)
LEVELS = ("STABLE", "LOW_MARGIN", "SUBCRITICAL", "UNSTABLE", "INVALID", "STALE",
          "NOT_APPLICABLE")


def write_sensor_mcap(csv_path: Path, out: Path, friction: float | None,
                      window: tuple[float, float] | None = None) -> np.ndarray:
    """The CSV as Odometry + Imu + Float64 topics (and a constant ``friction`` on
    ``/road_friction`` unless None); only rows with t in ``window`` [s) if given; returns the
    rows written (structured array)."""
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64
    from vehstab_core.logs.ros2msg import default_definition_source
    from vehstab_core.logs.writer import McapFileWriter, RecordingInfo

    rows = np.genfromtxt(csv_path, delimiter=",", names=True)
    if window is not None:
        rows = rows[(rows["t"] >= window[0]) & (rows["t"] < window[1])]
    with open(out, "wb") as stream, McapFileWriter(
            stream, default_definition_source(), RecordingInfo(preset="real run"),
            name=str(out)) as w:
        for row in rows:
            ns = int(round(float(row["t"]) * 1e9))
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            odom = Odometry()
            odom.header.stamp, odom.child_frame_id = stamp, "base_link"
            odom.twist.twist.linear.x = float(row["longitudinal_speed"])
            imu = Imu()
            imu.header.stamp, imu.header.frame_id = stamp, "base_link"
            imu.orientation_covariance[0] = -1.0
            imu.angular_velocity.z = float(row["yaw_rate"])
            imu.linear_acceleration.y = float(row["lateral_acceleration"])
            imu.linear_acceleration.x = float(row["longitudinal_acceleration"])
            # steering and odometry before the IMU (the trigger), as a car's drivers would
            if friction is not None:
                w.write("/road_friction", "std_msgs/msg/Float64",
                        serialize_message(Float64(data=friction)), ns, ns)
            w.write("/steering_angle", "std_msgs/msg/Float64",
                    serialize_message(Float64(data=float(row["steering_angle"]))), ns, ns)
            w.write("/odom", "nav_msgs/msg/Odometry", serialize_message(odom), ns + 1, ns)
            w.write("/imu", "sensor_msgs/msg/Imu", serialize_message(imu), ns + 2, ns)
    return rows


def _params_file(out: Path, region: Path, known_friction: bool) -> Path:
    """Overrides after the identified preset: the installed preset name (the nodes look presets
    up by name), the estimator's inputs, the monitor's region."""
    import yaml

    nodes = {"estimator": {"inputs": {"profile": "odometry+imu",
                                     "lateral_velocity": {"topic": ""},
                                     "steering_angle": {"timeout": 1.0},
                                     **({"friction": {"topic": "/road_friction",
                                                      "type": "std_msgs/msg/Float64",
                                                      "field": "data"}}
                                        if known_friction else {})},
                          "input_depth": 10000, "qos": {"depth": 10000}},
             "monitor": {"region_file": str(region), "state_depth": 10000,
                         "qos": {"depth": 10000}}}
    doc = {"/**": {"ros__parameters": {"preset": "vehicle"}},
           **{f"/**/{node}": {"ros__parameters": body} for node, body in nodes.items()}}
    path = out / "overrides.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _wait_for_line(log: Path, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in log.read_text():
            return
        time.sleep(0.5)
    raise SystemExit(f"no {text!r} in {log} after {timeout:g} s")


def _node(name: str) -> list[str]:
    """The command of node ``name``: its module run by this interpreter, so that the
    vehstab_ros and vehstab_core on this process's path run (a worktree's, not an older
    install's)."""
    return [sys.executable, "-m", f"vehstab_ros.{name}"]


def _start(name: str, *args: str, log: Path) -> subprocess.Popen:
    return subprocess.Popen([*_node(name), *args], stdout=log.open("w"),
                            stderr=subprocess.STDOUT)


def run_nodes(config: Path, region: Path, sensors: Path, out: Path, rate: float,
              known_friction: bool) -> Path:
    """Estimator, monitor and recorder as processes, the replay of ``sensors``; the recording."""
    ros = ["--ros-args", "--params-file", str(config), "--params-file",
           str(_params_file(out, region, known_friction))]
    rec_dir = out / "recording"
    procs = []
    try:
        procs.append(_start("recorder", *ros, "-p", "topics:=[/vehstab/state, "
                            "/vehstab/stability]", "-p", f"output_dir:={rec_dir}",
                            "-p", "queue_depth:=10000", log=out / "recorder.log"))
        procs.append(_start("monitor", *ros, log=out / "monitor.log"))
        procs.append(_start("estimator", *ros, log=out / "estimator.log"))
        _wait_for_line(out / "monitor.log", "subscribing", 300.0)  # region and basins loaded
        topics = ["/steering_angle", "/odom", "/imu"] + (["/road_friction"] if known_friction
                                                          else [])
        subprocess.run([*_node("replay"), str(sensors), "--rate", str(rate), "--topics",
                        *topics, "--wait-for-subscriber", "/imu"],
                       check=True, stdout=(out / "replay.log").open("w"),
                       stderr=subprocess.STDOUT, timeout=3600)
        time.sleep(5.0)  # the last statuses into the recording
    finally:
        for proc in reversed(procs):
            proc.send_signal(signal.SIGINT)
        for proc in reversed(procs):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
    found = sorted(rec_dir.glob("*.mcap"))
    if not found:
        raise SystemExit(f"no recording in {rec_dir} (see {out}/*.log)")
    return found[0]


def _stamp(msg) -> float:
    return msg.sec + 1e-9 * msg.nanosec


def read_recording(path: Path) -> tuple[dict[int, tuple[float, float]], list[tuple]]:
    """Estimated states by stamp [ns] -> (beta, sigma); statuses as (source stamp, level,
    steering margin [rad], basin distance [-])."""
    from vehstab_core.logs.reader import open_log

    states, statuses = {}, []
    with open_log(path) as reader:
        for item in reader.decoded_messages(["/vehstab/state", "/vehstab/stability"]):
            msg = item.message
            if hasattr(msg, "sideslip_angle"):
                ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                states[ns] = (msg.sideslip_angle, msg.sideslip_angle_stddev)
            else:
                statuses.append((_stamp(msg.source_stamp), LEVELS[msg.level],
                                 msg.steering_margin, msg.basin_distance))
    return states, statuses


def _errors(rows, states, window=None) -> dict[str, float]:
    t, err, sig = [], [], []
    for row in rows:
        ns = int(round(float(row["t"]) * 1e9))
        if ns not in states or (window and not window[0] <= row["t"] < window[1]):
            continue
        beta, sigma = states[ns]
        if math.isfinite(beta):
            t.append(row["t"])
            err.append(beta - float(row["sideslip_angle_reference"]))
            sig.append(sigma)
    e, s = np.abs(np.array(err)), np.array(sig)
    return {"states": len(e), "beta_rmse_rad": float(np.sqrt(np.mean(e ** 2))),
            "beta_max_error_rad": float(e.max()), "within_1sigma": float(np.mean(e <= s)),
            "within_2sigma": float(np.mean(e <= 2 * s))}


def summarise(rows, states, statuses) -> dict:
    """The figures of the run (see the module docstring)."""
    levels = Counter(level for _, level, _, _ in statuses)
    corners = {}
    for lo, hi in CORNERS:
        inside = [(level, m, b) for t, level, m, b in statuses if lo <= t < hi]
        margins = [m for _, m, _ in inside if math.isfinite(m)]
        basins = [b for _, _, b in inside if math.isfinite(b)]
        corners[f"{lo:g}-{hi:g}s"] = {"levels": dict(Counter(lv for lv, _, _ in inside)),
                                      "min_steering_margin_rad": min(margins, default=None),
                                      "min_basin_distance": min(basins, default=None)}
    return {"rows": len(rows), "estimated_states": len(states), "statuses": len(statuses),
            "whole_run": _errors(rows, states),
            "held_out_300_425s": _errors(rows, states, HELD_OUT),
            "levels": dict(levels), "hardest_corners": corners}


def plot_run(rows, states, statuses, region_path: Path, img: Path) -> list[Path]:
    """Figures of the node run: the operating points (V_x, delta) over the identified region,
    and beta, the level and the basin distance over time (docs/real_run.md)."""
    from vehstab_core.analysis.limits import grip_limit
    from vehstab_core.region.batch import assess_batch
    from vehstab_core.region.table import load_region
    from vehstab_core.viz.canvas import new_figure, save_figure

    region = load_region(region_path)
    t = np.array([float(r["t"]) for r in rows])
    v = np.array([float(r["longitudinal_speed"]) for r in rows])
    d = np.array([float(r["steering_angle"]) for r in rows])
    # assessed levels only: the STALE status after the last state carries that state's stamp
    level_of = {round(st[0], 6): st for st in statuses if st[1] in LEVELS[:4]}
    lv = np.array([LEVELS.index(level_of[round(x, 6)][1]) if round(x, 6) in level_of else -1
                   for x in t])
    vg, dg = np.meshgrid(np.linspace(v.min() * 0.9, v.max() * 1.05, 70), np.linspace(-0.3, 0.3, 81))
    ok = assess_batch(region, dg, vg, 0.0, 0.0).level.reshape(dg.shape) != 3  # 3 = UNSTABLE
    fig = new_figure((7, 4.5))
    ax = fig.add_subplot()
    ax.contourf(vg, dg, ok, levels=[-0.5, 0.5, 1.5], colors=["#f4c7c3", "#e6f2e6"])
    for k, colour in ((0, "tab:green"), (1, "tab:orange"), (2, "tab:purple"), (3, "tab:red")):
        sel = lv == k
        if sel.any():
            ax.plot(v[sel], d[sel], ".", ms=1.5, color=colour, label=f"{LEVELS[k]} ({sel.sum()})")
    speeds = np.linspace(max(v.min(), 10.0), v.max(), 8)
    grip = [grip_limit(region.params, float(x)) for x in speeds]
    ax.plot(speeds, [g.steering_angle for g in grip], "k--", lw=1,
            label="grip limit (largest steady a_y; mirrored)")
    ax.plot(speeds, [-g.steering_angle for g in grip], "k--", lw=1)
    ax.set_xlabel("V_x [m/s]")
    ax.set_ylabel("steering angle delta [rad]")
    ax.set_title("operating points of the run over the identified region\n(green: a stable "
                 "equilibrium exists, red: none)")
    ax.legend(fontsize="small", markerscale=6)
    img.mkdir(parents=True, exist_ok=True)
    out = [img / "nodes_operating_points.png", img / "nodes_levels_over_time.png"]
    save_figure(fig, out[0], dpi=110)
    fig = new_figure((9, 6))
    a1, a2, a3 = (fig.add_subplot(3, 1, k) for k in (1, 2, 3))
    ns = np.array([int(round(x * 1e9)) for x in t])
    est = np.array([states.get(n, (math.nan, math.nan))[0] for n in ns])
    a1.plot(t, [float(r["sideslip_angle_reference"]) for r in rows], lw=0.7, label="measured")
    a1.plot(t, est, lw=0.7, label="estimated (estimator node)")
    a1.set_ylabel("beta [rad]")
    a1.legend(fontsize="small")
    a2.step(t, lv, where="post", lw=0.7)
    a2.set_yticks(range(4), LEVELS[:4])
    a2.set_ylim(-0.5, 3.5)
    st_t = np.array([x[0] for x in statuses])
    a3.plot(st_t, [x[3] for x in statuses], lw=0.7)
    a3.set_ylabel("basin distance [-]")
    a3.set_xlabel("t [s]")
    for a in (a1, a2, a3):
        for lo, hi in CORNERS:
            a.axvspan(lo, hi, color="0.9")
        a.grid(True, alpha=0.3)
    a1.set_title("the run through estimator and monitor nodes (grey: the hardest corners)")
    save_figure(fig, out[1], dpi=110)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv", type=Path, help="the run's CSV (columns of docs/real_run.md)")
    ap.add_argument("--config", type=Path, help="identified preset (car.yaml); required")
    ap.add_argument("--region", type=Path, help="its region (vehstab precompute); required")
    ap.add_argument("--out", type=Path, required=True, help="working directory (logs, MCAPs)")
    ap.add_argument("--rate", type=float, default=2.0, help="replay speed factor (default 2)")
    ap.add_argument("--unknown-friction", action="store_true",
                    help="no friction input: the monitor takes the worst case over its "
                    "mu_interval (about ten times the work per state)")
    ap.add_argument("--sensor-mcap-only", type=float, nargs=2, metavar=("T0", "T1"),
                    help="only write DIR/sensors.mcap of the rows with t in [T0, T1) s and no "
                    "friction topic (how src/vehstab_core/test/data/sideslip_run_sample.mcap "
                    "was made), then stop")
    ap.add_argument("--figures", type=Path, default=None, metavar="IMG_DIR",
                    help="also draw the run's figures there (docs/img/real_run)")
    ap.add_argument("--rerun", action="store_true",
                    help="also convert the recording to a rerun file DIR/real_run_nodes.rrd "
                    "(with the region's overlays)")
    ap.add_argument("--from-recording", type=Path, default=None, metavar="MCAP",
                    help="do not run the nodes: summarise (and draw) this earlier recording")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    sensors = args.out / "sensors.mcap"
    if args.sensor_mcap_only:
        rows = write_sensor_mcap(args.csv, sensors, None, tuple(args.sensor_mcap_only))
        print(f"wrote {sensors} ({len(rows)} rows x 3 topics)")
        return 0
    if args.config is None or args.region is None:
        ap.error("--config and --region are required (unless --sensor-mcap-only)")
    from vehstab_core.model.params import load_preset

    mu = None if args.unknown_friction else load_preset(args.config).model.road.mu
    if args.from_recording is None:
        rows = write_sensor_mcap(args.csv, sensors, mu)
        print(f"wrote {sensors} ({len(rows)} rows x 3 topics)")
        recording = run_nodes(args.config.resolve(), args.region.resolve(), sensors, args.out,
                              args.rate, mu is not None)
    else:
        rows, recording = np.genfromtxt(args.csv, delimiter=",", names=True), args.from_recording
    states, statuses = read_recording(recording)
    if args.figures is not None:
        for path in plot_run(rows, states, statuses, args.region, args.figures):
            print(f"wrote {path}")
    if args.rerun:
        rrd = args.out / "real_run_nodes.rrd"
        subprocess.run([sys.executable, "-m", "vehstab_core.cli", "rerun", str(recording),
                        "--save", str(rrd), "--region", str(args.region), "--config",
                        str(args.config)], check=True, timeout=1800)
        print(f"wrote {rrd} ({rrd.stat().st_size} bytes)")
    result = {"csv": args.csv.name, "replay_rate": args.rate, "recording": recording.name,
              "friction": "unknown (worst case)" if mu is None else mu,
              **summarise(rows, states, statuses)}
    print(json.dumps(result, indent=2))
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

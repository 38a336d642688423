"""The figure and the generated tables of docs/early_warning.md from the bench's result dict."""

from __future__ import annotations

from pathlib import Path

from vehstab_core.viz.early_warning import plot_operating_points

BEGIN, END = "<!-- early-warning:begin -->", "<!-- early-warning:end -->"
TITLES = {"own_model": "own model (single-track truth)",
          "commonroad_mb": "independent plant (CommonRoad multi-body BMW 320i)"}
MONITOR_ORDER = ("vehstab_predictive", "vehstab_static", "envelope", "stanford_envelope")


def _f(x, nd: int = 2) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def _ci(pair) -> str:
    return "-" if pair is None else f"{pair[0]:.2f}-{pair[1]:.2f}"


def _cell(op: dict, knob: str) -> str:
    if not op["reached"]:
        lo, hi = op["measured_range_per_hour"]
        b = op.get("best_measured_below")
        if hi <= op["false_alarms_per_hour"] and b:
            return (f"not reached: at most {hi:.2f}/h; its best there: "
                    f"{_f(b['median_lead_time_s'])} s, missed {b['missed_events']}/{b['events']} "
                    f"({knob} {b[knob]:g}: {b['false_alarms_per_hour']:.2f}/h "
                    f"[{_ci(b['false_alarms_per_hour_95ci'])}])")
        return f"not reached (measured {lo:.2f}-{hi:.1f}/h)"
    b, a = op["measured_below"], op["measured_above"]
    return (f"**{_f(op['median_lead_time_s'])} s**, missed {op['missed_events']}/{op['events']}"
            f" ({knob} {b[knob]:g}: {b['false_alarms_per_hour']:.2f}/h "
            f"[{_ci(b['false_alarms_per_hour_95ci'])}]"
            + ("" if a is b or a[knob] == b[knob] else
               f"; {a[knob]:g}: {a['false_alarms_per_hour']:.2f}/h "
               f"[{_ci(a['false_alarms_per_hour_95ci'])}]") + ")")


def suite_tables(name: str, s: dict, knobs: dict) -> list[str]:
    out = [f"### {TITLES.get(name, name)}", "",
           f"{s['hours_of_benign_driving']:.2f} h of benign driving, {s['runs']} runs, "
           f"{s['losses_of_control']} losses of control ({s['losses_in_benign_driving']} in "
           f"benign driving), {s['ploughs']} ploughs.", "",
           "| monitor | at 1 / h | at 3 / h | at 10 / h |", "| --- | --- | --- | --- |"]
    for m in MONITOR_ORDER:
        ops = s["operating_points"].get(m)
        if ops is None:
            continue
        out.append(f"| {m} | " + " | ".join(_cell(ops[f"at_{n}_per_hour"], knobs[m])
                                           for n in (1, 3, 10)) + " |")
    g = s["goal"]
    out += ["", f"Goal at {g['rate_per_hour']:g} / h: missed losses {g['missed_losses']}, "
            f"median lead {_f(g['median_lead_time_s'])} s against the better baseline's "
            f"{_f(g['better_baseline_median_lead_time_s'])} s (ratio "
            f"{_f(g['ratio_to_better_baseline'])}); zero missed: {g['zero_missed']}, "
            f">= 1.5 s: {g['lead_at_least_1_5_s']}, >= 1.5 x baseline: "
            f"{g['lead_at_least_1_5x_baseline']}"
            + ("." if g.get("vehstab_predictive_reached", True) else
               f" (vehstab_predictive at {g['rate_per_hour']:g} / h: {g['note']})."),
            ""]
    out += ["| family | runs | losses of control | ploughs |", "| --- | --- | --- | --- |"]
    out += [f"| {f} | {v['runs']} | {v['losses_of_control']} | {v['ploughs']} |"
            for f, v in s["families"].items()]
    out += plough_table(s, knobs) + [""]
    return out


def _plough_cell(s: dict, m: str, op: dict, knob: str) -> str:
    if op["reached"]:
        return f"{op['plough_missed']}/{s['ploughs']}, {_f(op['plough_median_lead_time_s'])} s"
    b = op.get("best_measured_below")
    point = None if b is None else next(
        (p for p in s.get("curves", {}).get(m, []) if p[knob] == b[knob]), None)
    if point is None:
        return "-"
    # the rate is not reached: the point the loss table quotes as the best below it
    pl = point["plough"]
    return (f"not reached; at {knob} {b[knob]:g}: {pl['missed_events']}/{pl['events']}, "
            f"{_f(pl['median_lead_time_s'])} s")


def plough_table(s: dict, knobs: dict) -> list[str]:
    out = ["", "Plough class at the same operating points (each monitor's scored warning as it "
           "is: vehstab's UNSTABLE level; vehstab's grip/plough criterion raises LOW_MARGIN, "
           "which no monitor here scores):", "",
           "| monitor | at 1 / h: ploughs missed, median lead | at 3 / h | at 10 / h |",
           "| --- | --- | --- | --- |"]
    for m in MONITOR_ORDER:
        ops = s["operating_points"].get(m)
        if ops is None:
            continue
        cells = [_plough_cell(s, m, ops[f"at_{n}_per_hour"], knobs[m]) for n in (1, 3, 10)]
        out.append(f"| {m} | " + " | ".join(cells) + " |")
    return out


def limits_table(s: dict) -> list[str]:
    rows = s.get("limits_identified_vs_plant", {}).get("rows", [])
    if not rows:
        return []
    out = ["### Identified region against the plant's empirical limits", "",
           "| mu | V_x [m/s] | plant critical angle (99 % of max a_y) / region's fold [rad] | "
           "steering at max a_y plant / identified [rad] | limit a_y plant / identified "
           "[m/s^2] | identified limit kind |", "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        out.append(f"| {r['mu']:g} | {r['speed_mps']:g} | "
                   f"{_f(r['plant_critical_steering_angle_rad'], 4)} / "
                   f"{_f(r['region_critical_steering_angle_rad'], 4)} | "
                   f"{_f(r['plant_steering_at_max_lateral_acceleration_rad'], 4)} / "
                   f"{_f(r['identified_steering_at_limit_rad'], 4)} | "
                   f"{_f(r['plant_limit_lateral_acceleration_mps2'])} / "
                   f"{_f(r['identified_limit_lateral_acceleration_mps2'])} | "
                   f"{r['identified_limit_kind']} |")
    return out + ["", "(- : the identified region has no fold at that speed: its limit is the "
                  "a_y plateau, a plough.)", ""]


def write_outputs(result: dict, img: Path, doc: Path) -> None:
    img.mkdir(parents=True, exist_ok=True)
    knobs = {m: d["knob"] for m, d in result["monitors"].items() if isinstance(d, dict)}
    suites = {TITLES[n]: result[n]["curves"] for n in TITLES if n in result}
    fig_path = img / "early_warning_operating_points.png"
    plot_operating_points(suites, path=fig_path)
    lines = [BEGIN, "", f"Generated by `bench/early_warning.py` at revision "
             f"`{result['revision'][:10]}` ({result['generated']}; uncommitted files: "
             f"{len(result['uncommitted_files'])}; wall {result['runtime']['wall_s']:.0f} s).", "",
             f"![operating points](img/{fig_path.name})", ""]
    for name in TITLES:
        if name in result:
            lines += suite_tables(name, result[name], knobs)
            if name == "commonroad_mb":
                lines += limits_table(result[name])
    lines.append(END)
    text = doc.read_text() if doc.exists() else f"{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        text += f"\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    doc.write_text(head + "\n".join(lines) + tail)
    print(f"wrote {fig_path} and the tables of {doc}")

"""Readable tables of command results, with rich (plain text when not a terminal; NO_COLOR honoured)."""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TextIO

from rich import box
from rich.console import Console
from rich.table import Table

from impedtool.commands.result import CommandResult

ROTATIONAL_UNITS_NOTE = "rotational axes (rx ry rz): N*m/rad, N*m*s/rad, kg*m^2, N*m, rad"


def make_console(stream: TextIO | None = None) -> Console:
    stream = stream or sys.stdout
    is_tty = stream.isatty()
    return Console(file=stream, no_color="NO_COLOR" in os.environ or not is_tty,
                   highlight=False, soft_wrap=False, width=None if is_tty else 160)


def fmt(value: Any, digits: int = 4) -> str:
    """A number for a table: 4 significant digits, '-' for unknown, 'inf' for infinite."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, str):
        return value
    if isinstance(value, float) and not math.isfinite(value):
        return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
    if value == 0:
        return "0"
    magnitude = abs(value)
    if 1e-3 <= magnitude < 1e5:
        return f"{value:.{digits}g}"
    return f"{value:.{digits - 1}e}"


def table(title: str, columns: Sequence[str], rows: Iterable[Sequence[str]],
          console: Console) -> Table:
    t = Table(title=title, box=box.SIMPLE_HEAD if console.is_terminal else box.ASCII2,
              title_justify="left", show_edge=False)
    for i, col in enumerate(columns):
        t.add_column(col, justify="left" if i == 0 else "right")
    for row in rows:
        t.add_row(*row)
    return t


def verdict(result: CommandResult) -> str:
    return "PASS" if result.passed else "FAIL"


def print_header(result: CommandResult, console: Console) -> None:
    console.print(f"[bold]impedtool {result.command}[/bold]: {result.spec or 'built-in default'}")


def print_notes(result: CommandResult, console: Console) -> None:
    for note in result.notes:
        console.print(f"note: {note}")
    style = "green" if result.passed else "red"
    console.print(f"[bold {style}]{verdict(result)}[/bold {style}]")


def render_derive(result: CommandResult, console: Console) -> None:
    print_header(result, console)
    tasks = result.inputs["task"]
    designs = result.inputs["impedance"]
    rows = []
    for axis, bounds in result.results["axes"].items():
        task = tasks[axis]
        design = designs.get(axis, {})
        rows.append([
            axis, fmt(task["force_limit"]), fmt(task["max_position_error"]),
            fmt(task["max_velocity_error"]), fmt(task["max_acceleration_error"]),
            fmt(bounds["stiffness_max"]), fmt(bounds["damping_max"]), fmt(bounds["inertia_max"]),
            fmt(design.get("stiffness")), fmt(design.get("damping")), fmt(design.get("inertia")),
            fmt(bounds["peak_force"]), fmt(bounds["force_margin"]),
            fmt(bounds["within_force_limit"]),
        ])
    console.print(table(
        "Force-limit bounds (eqs. 4-3 to 4-6)",
        ["axis", "F_M [N]", "dx [m]", "dv [m/s]", "da [m/s^2]", "K_max [N/m]", "B_max [N*s/m]",
         "J_max [kg]", "K", "B", "J", "peak [N]", "margin [N]", "ok"], rows, console))
    if any(a in ("rx", "ry", "rz") for a in result.results["axes"]):
        console.print(f"  {ROTATIONAL_UNITS_NOTE}")
    ins = result.results.get("insertion")
    if ins:
        pairs: list[tuple[str, Any]] = [
            ("insertion / lateral axis", f"{ins['insertion_axis']} / {ins['lateral_axis']}"),
            ("geometry factor Y_mis/(Z_R-Z_D)", ins["geometry_factor"]),
            ("friction limit cot(theta)", ins["friction_limit"]),
            ("min K_ins/K_lat, chamfer (eq. 4-16)", ins["min_stiffness_ratio"]),
            ("min K_ins/K_lat, slot", ins["min_slot_stiffness_ratio"]),
            ("design K_ins/K_lat", ins["stiffness_ratio"]),
            ("design max friction, chamfer", ins["max_friction"]),
            ("design max friction, slot", ins["slot_max_friction"]),
            ("chamfer margin F_T - F_mu [N]", ins["chamfer_margin"]),
            ("slot margin [N]", ins["slot_margin"]),
            ("chamfer ok", ins["chamfer_ok"]),
            ("slot ok", ins["slot_ok"]),
        ]
        console.print(table("Chamfered insertion (section 4.1.2)", ["quantity", "value"],
                            ([k, fmt(v)] for k, v in pairs), console))
    rec = result.results.get("recommended")
    if rec:
        console.print(table(
            "Recommended design: stiffest within force limits and jamming ratio",
            ["axis", "K", "B", "J", "peak [N]", "margin [N]", "limited by"],
            ([a, fmt(r["stiffness"]), fmt(r["damping"]), fmt(r["inertia"]), fmt(r["peak_force"]),
              fmt(r["force_margin"]), r["limited_by"]] for a, r in rec.items()), console))
    elif rec is None:
        console.print("Recommended design: none (no stiffness ratio avoids jamming)")
    print_notes(result, console)


def render_summary(results: Sequence[CommandResult], console: Console,
                   columns: Sequence[tuple[str, Callable[[CommandResult], Any]]]) -> None:
    """One row per spec, for runs over many files; notes only for the failing ones."""
    rows = [[r.spec or "-", *(fmt(get(r)) for _, get in columns), verdict(r)] for r in results]
    console.print(table(f"impedtool {results[0].command}: {len(results)} specs",
                        ["spec", *(name for name, _ in columns), "verdict"], rows, console))
    for r in results:
        if not r.passed:
            for note in r.notes:
                console.print(f"{r.spec}: note: {note}")
    failed = sum(not r.passed for r in results)
    console.print(f"{len(results) - failed} passed, {failed} failed")


def _insertion(key: str) -> Callable[[CommandResult], Any]:
    return lambda r: (r.results.get("insertion") or {}).get(key)


def _force_ok(r: CommandResult) -> Any:
    verdicts = [a["within_force_limit"] for a in r.results["axes"].values()
                if a["within_force_limit"] is not None]
    return all(verdicts) if verdicts else None


def render_derive_all(results: Sequence[CommandResult], console: Console) -> None:
    """Full tables for one spec; a summary row per spec for several."""
    if len(results) == 1:
        render_derive(results[0], console)
        return
    render_summary(results, console, [
        ("force ok", _force_ok),
        ("K_ins/K_lat", _insertion("stiffness_ratio")),
        ("min ratio", _insertion("required_stiffness_ratio")),
        ("max friction", _insertion("max_friction")),
        ("chamfer ok", _insertion("chamfer_ok")),
        ("slot ok", _insertion("slot_ok")),
    ])


def _stability_axis(title: str, entry: dict[str, Any], console: Console) -> None:
    boundaries = entry["boundaries"]
    first = boundaries[0]
    closed = first.get("stiffness_min_zero_delay_closed_form")
    columns = ["B [N*s/m]"]
    if closed is not None:
        columns.append("K_min T=0, eq. 5-11")
    columns += [f"K_min T={fmt(b['delay'])} s" for b in boundaries]
    columns.append(f"stable K at T={fmt(boundaries[0]['delay'])} s")
    rows = []
    for i, damping in enumerate(first["damping"]):
        row = [fmt(damping)]
        if closed is not None:
            row.append(fmt(closed[i]))
        row += [fmt(b["stiffness_min"][i]) if b["stiffness_min"][i] is not None else "none"
                for b in boundaries]
        intervals = first["stable_intervals"][i]
        row.append(" U ".join(f"[{fmt(lo)}, {fmt(hi)})" for lo, hi in intervals) or "none")
        rows.append(row)
    console.print(table(title, columns, rows, console))
    extra = []
    if entry.get("zero_delay_unconditionally_stable") is not None:
        extra.append("every B, K > 0 stable at T = 0 (eq. 5-12 for all B): "
                     + fmt(entry["zero_delay_unconditionally_stable"]))
    if entry.get("neutral_stiffness_bound"):
        extra.append(f"B -> 0 edge: K below {fmt(entry['neutral_stiffness_bound'])} N/m is "
                     "unstable for small enough B (neutral limit Km Je / Jeq)")
    for line in extra:
        console.print(f"  {line}")
    design = entry.get("design")
    if design:
        pairs = [
            ("B, K", f"{fmt(design['damping'])} N*s/m, {fmt(design['stiffness'])} N/m"),
            ("stable at T = " + fmt(design["delay"]) + " s", fmt(design["stable"])),
            ("rightmost root [rad/s]", f"{fmt(design['rightmost_root'][0])} "
                                       f"{design['rightmost_root'][1]:+.4g}j"),
            ("K_min at this B", fmt(design["stiffness_min"])),
            ("stiffness margin K/K_min", fmt(design["stiffness_margin"])),
            ("delay margin [s]", fmt(design["delay_margin"])
             + ("" if design["delay_margin_exact"] else " (scan)")),
            ("delay beyond nominal [s]", fmt(design["delay_margin_excess"])),
            ("required margins (K, delay)", f"{fmt(design['required_stiffness_margin'])}, "
                                            f"{fmt(design['required_delay_margin'])}"),
            ("design ok", fmt(design["pass"])),
        ]
        console.print(table("  design", ["quantity", "value"], ([k, v] for k, v in pairs),
                            console))
    sweep = entry.get("sweep")
    if sweep:
        cols = [sweep["parameter"], *(f"K_min at B={fmt(b)}" for b in sweep["damping"])]
        rows = [[fmt(v), *(fmt(k) if k is not None else "none" for k in row)]
                for v, row in zip(sweep["values"], sweep["stiffness_min"], strict=True)]
        console.print(table(f"  sweep: {sweep['description']}", cols, rows, console))


def render_stability_all(results: Sequence[CommandResult], console: Console) -> None:
    for result in results:
        print_header(result, console)
        for axis, entry in result.results["axes"].items():
            model = result.inputs["axes"][axis]
            arm, env = model["manipulator"], model["environment"]
            title = (f"axis {axis}: arm Jm={fmt(arm['inertia'])} kg, Bm={fmt(arm['damping'])}, "
                     f"Km={fmt(arm['stiffness'])} N/m; environment Je={fmt(env['inertia'])}, "
                     f"Be={fmt(env['damping'])}, Ke={fmt(env['stiffness'])}")
            if model["series_stiffness"]:
                title += f"; series Ks={fmt(model['series_stiffness'])}"
            if model["added_inertia"]:
                title += f"; added inertia {fmt(model['added_inertia'])} kg"
            _stability_axis(title, entry, console)
        dual = result.results.get("dual_arm")
        if dual:
            for axis, entry in dual["axes"].items():
                c = dual["coupling"]
                _stability_axis(f"dual arm, axis {axis}: {dual['mode']}, coupling "
                                f"Kc={fmt(c['stiffness'])} N/m, Bc={fmt(c['damping'])}",
                                entry, console)
        print_notes(result, console)


def _ci(entry: dict[str, Any], name: str) -> str:
    if entry["fit_ci"].get(name) is None:
        return "(not fitted)"
    lo, hi = entry["fit_ci"][name]
    return f"[{fmt(lo)}, {fmt(hi)}]"


def render_verify_all(results: Sequence[CommandResult], console: Console) -> None:
    for result in results:
        files = ", ".join(m["file"] for m in result.inputs["measurements"])
        console.print(f"[bold]impedtool verify[/bold]: {files}"
                      + (f" against {result.spec}" if result.spec else "")
                      + f" ({result.inputs['excitation']} excitation)")
        rows = []
        for axis, e in result.results["axes"].items():
            band = e.get("coherent_band")
            if "fit" not in e:
                rows.append([axis, "-", "-", "-", "-", "none", "-", fmt(e["pass"])])
                continue
            fit = e["fit"]
            comp = e.get("comparison")
            deviation = (f"{comp['worst_magnitude_db']:+.2f} dB @ "
                         f"{fmt(comp['worst_magnitude_frequency'])} Hz, "
                         f"{comp['worst_phase_deg']:+.1f} deg @ "
                         f"{fmt(comp['worst_phase_frequency'])} Hz") if comp else "-"
            rows.append([
                axis,
                f"{fmt(fit['stiffness'])} {_ci(e, 'stiffness')}",
                f"{fmt(fit['damping'])} {_ci(e, 'damping')}",
                f"{fmt(fit['inertia'])} {_ci(e, 'inertia')}",
                f"{fmt(fit['delay'])} {_ci(e, 'delay')}",
                f"{fmt(band[0])}-{fmt(band[1])}",
                deviation,
                fmt(e["pass"]),
            ])
        console.print(table(
            "Identified impedance Z = K + B s + J s^2, times exp(s T) (95 % intervals)",
            ["axis", "K [N/m]", "B [N*s/m]", "J [kg]", "delay T [s]", "coherent band [Hz]",
             "worst deviation from spec", "ok"], rows, console))
        for axis, e in result.results["axes"].items():
            if "mean_magnitude_db" in e:
                console.print(f"  {axis}: mean |Z| over the band {e['mean_magnitude_db']:.2f} dB "
                              f"re 1 SI unit = {fmt(e['mean_magnitude'])} (the analyser reading "
                              "of report section 6.3)")
        matrix = result.results.get("matrix")
        if matrix:
            pairs = [[k, fmt(v)] for k, v in matrix["max_cross_ratio"].items()]
            console.print(table(
                f"Cross-impedances over {fmt(matrix['band'][0])}-{fmt(matrix['band'][1])} Hz: "
                "max |Z_ij| / |Z_jj|", ["i,j", "ratio"], pairs, console))
            bw = matrix["decoupled_bandwidth"]
            console.print(f"  decoupled (all ratios < {matrix['decoupling_threshold']:g}) up to "
                          f"{fmt(bw) + ' Hz' if bw is not None else 'no frequency'}")
        print_notes(result, console)


def render_export_all(results: Sequence[CommandResult], console: Console) -> None:
    for result in results:
        console.print(f"[bold]impedtool export[/bold] {result.spec} -> {result.inputs['target']}")
        departures = result.results.get("departures") or []
        rows = [[d["axis"], fmt(d["stiffness_spec"]), fmt(d["stiffness_exported"]),
                 fmt(d["damping_spec"]), fmt(d["damping_exported"]),
                 fmt(d["inertia_spec"]), fmt(d["inertia_exported"]),
                 f"{d['worst_relative']:.2%}" if math.isfinite(d["worst_relative"]) else "inf"]
                for d in departures]
        if rows:
            console.print(table("Exported behaviour against the spec (SI)",
                                ["axis", "K spec", "K exported", "B spec", "B exported",
                                 "J spec", "J exported", "departure"], rows, console))
        print_notes(result, console)


def render_simulate_all(results: Sequence[CommandResult], console: Console) -> None:
    for result in results:
        print_header(result, console)
        r = result.results
        pairs = [("success", r["success"]), ("jam location", r["jam_location"] or "-"),
                 ("wedged", r["wedged"]), ("final depth [m]", r["final_depth"]),
                 ("time to insert [s]", r["time_to_insert"]),
                 ("peak / RMS contact force [N]", f"{fmt(r['peak_contact_force'])} / "
                                                 f"{fmt(r['rms_contact_force'])}"),
                 *((f"peak / RMS interface force {a}", f"{fmt(v)} / {fmt(r['rms_force'][a])}")
                   for a, v in r["peak_force"].items()),
                 ("limit-cycle amplitude [N]", r["limit_cycle_amplitude"]),
                 ("quasi-static analysis (derive): passes", r["analytic"]["chamfer_ok"]
                  and r["analytic"]["slot_ok"])]
        console.print(table("Insertion outcome", ["quantity", "value"],
                            ([k, fmt(v)] for k, v in pairs), console))
        sweep = r.get("sweep")
        if sweep:
            rows = [[fmt(v), fmt(o["success"]), o["jam_location"] or "-", fmt(o["final_depth"]),
                     fmt(max(o["peak_force"].values()))]
                    for v, o in zip(sweep["values"], sweep["outcomes"], strict=True)]
            console.print(table(f"sweep over {sweep['parameter']}",
                                [sweep["parameter"], "success", "jam", "final depth [m]",
                                 "peak force"], rows, console))
            for key in ("empirical_min_stiffness_ratio", "analytic_min_stiffness_ratio",
                        "empirical_max_friction", "analytic_max_friction"):
                if key in sweep:
                    console.print(f"  {key.replace('_', ' ')}: {fmt(sweep[key])}")
        print_notes(result, console)


def render_rank_all(results: Sequence[CommandResult], console: Console) -> None:
    for result in results:
        rows = []
        for i, m in enumerate(result.results["ranking"], start=1):
            rows.append([str(i), m["name"], fmt(m["completed"]), fmt(m["peak_force"]),
                         fmt(m["rms_force"]), fmt(m["stall_time"]), fmt(m["force_oscillation"]),
                         fmt(m["rms_jerk"]), str(m["impedance"] or "-")])
        console.print(table("Trials ranked: completion, then peak force, then smoothness",
                            ["#", "trial", "completed", "peak F [N]", "RMS F [N]", "stall [s]",
                             "oscillation [N]", "RMS jerk [m/s^3]", "impedance"], rows, console))
        rec = result.results.get("recommended")
        if rec:
            console.print(f"recommended: {rec['file']} ({rec['impedance'] or 'impedance not given'})")
            for reason in rec["reasons"]:
                console.print(f"  - {reason}")
        print_notes(result, console)

"""``teleteach bench`` without ``--json``: the benchmark's figures as a table."""

from __future__ import annotations

from rich.console import Console
from rich.table import Table


def print_bench(b: dict, console: Console) -> None:
    table = Table(title="teleteach bench")
    table.add_column("figure")
    table.add_column("median", justify="right")
    table.add_column("p99", justify="right")
    _stats_row(table, "floor: mj_step + Pinocchio terms (µs)", b["floor_us"])
    for role, st in b["station_tick_us"].items():
        _stats_row(table, f"{role} tick (µs)", st)
        for name, sec in b["breakdown_by_station_us"][role].items():
            _stats_row(table, f"  {name}", sec)
    lq = b["learner_quality"]
    _stats_row(table, "learner tick, 3 motion + 3 force, N=50 (µs)", b["learner_tick_us"])
    theirs = lq["pydmps_rmse_mm"]
    table.add_row(
        "circle reproduction RMSE: teleteach / pydmps batch (mm)",
        f"{lq['teleteach_rmse_mm']:.2f} / " + ("—" if theirs is None else f"{theirs:.2f}"),
        "",
    )
    r = b["rtt_us"]
    _stats_row(table, "Zenoh RTT, project path (µs)", r["project"], digits=0)
    _stats_row(table, "Zenoh RTT, bare (µs)", r["bare_zenoh"], digits=0)
    table.add_row("RTT ratio project / bare", f"{r['ratio']:.2f}", "")
    table.add_row("in-process real-time factor", f"{b['inproc_realtime_factor']:.2f}", "")
    ps = b["paper_scenario"]
    table.add_row(
        f"{ps['scenario']} scenario in process: {ps['sim_s']:.0f} s simulated in "
        f"{ps['wall_s']:.0f} s (real-time factor)",
        f"{ps['realtime_factor']:.2f}",
        "",
    )
    for role, st in ps["tick_us"].items():
        _stats_row(table, f"  {role} full tick (µs)", st)
    d = b["deadline_misses"]
    table.add_row(
        "late ticks: stations / bare loops",
        f"{100 * d['project']:.2f}% / {100 * d['bare_loop']:.2f}%",
        "",
    )
    _overhead_rows(table, b)
    _link_rows(table, b)
    _rolling_rows(table, b)
    console.print(table)


def _link_rows(table: Table, b: dict) -> None:
    """The link security's figures, where the bench ran them."""
    if "hmac_seal_open_us" in b:
        mac = b["hmac_seal_open_us"]
        table.add_row("frame HMAC seal / open per message (µs)", f"{mac['seal']:.1f} / "
                      f"{mac['open']:.1f}", "")  # fmt: skip
    if "tls_rtt_over_tcp" in b:
        tls = b["tls_rtt_over_tcp"]
        _stats_row(table, "Zenoh RTT over mutual TLS + ACL (µs)", tls["tls"], digits=0)
        _stats_row(table, "Zenoh RTT over TCP, same run (µs)", tls["tcp"], digits=0)
        table.add_row("RTT ratio TLS / TCP", f"{tls['ratio']:.2f}", "")


def _rolling_rows(table: Table, b: dict) -> None:
    """P2's rolling figures, where the bench ran them."""
    if "rolling_student_tick_us" not in b:
        return
    _stats_row(table, "dough step (µs)", b["dough_us"])
    _stats_row(table, "Kalman filter step (µs)", b["kalman_us"])
    _stats_row(table, "LWPR update (µs)", b["lwpr_update_us"])
    _stats_row(table, "rolling arm tick, rolling (µs)", b["rolling_student_tick_us"])
    rs = b.get("rolling_scenario")
    if rs:
        table.add_row(
            f"dough scenario in process: {rs['sim_s']:.0f} s simulated, "
            f"{rs['phases_passed']}/{rs['phases']} phases passed (real-time factor)",
            f"{rs['realtime_factor']:.2f}",
            "",
        )


def _stats_row(table: Table, figure: str, st: dict, digits: int = 1) -> None:
    """A row of ``figure``'s median and p99 with ``digits`` decimals."""
    table.add_row(figure, f"{st['median']:.{digits}f}", f"{st['p99']:.{digits}f}")


def _overhead_rows(table: Table, b: dict) -> None:
    """The rows of the figures a bench may leave out: the dashboard's, netem's, TDPA's, sweep's."""
    if "dashboard_tick_ratio" in b:
        dv = b["dashboard_tick_us"]
        table.add_row(
            "in-process round (both ticks), Rerun logging on / off (µs)",
            f"{dv['on_us']:.0f} / {dv['off_us']:.0f}",
            f"×{b['dashboard_tick_ratio']:.3f}",
        )
    if "rolling_dashboard_tick_ratio" in b:
        dv = b["rolling_dashboard_tick_us"]
        table.add_row(
            "rolling stations in process, Rerun logging on / off (µs a round)",
            f"{dv['on_us']:.0f} / {dv['off_us']:.0f}",
            f"×{b['rolling_dashboard_tick_ratio']:.3f}",
        )
    if "netem_us_per_message" in b:
        nv = b["netem_vs_decode"]
        table.add_row(
            "netem per message: impairment / decode+validate (µs)",
            f"{nv['impairment']:.2f} / {nv['decode_validate']:.2f}",
            "",
        )
        table.add_row("TDPA, both ends, per tick (µs)", f"{b['tdpa_us_per_message']:.2f}", "")
        sw = b["sweep"]
        table.add_row(
            f"sweep: {sw['runs']} runs × {sw['sim_s_per_run']:g} s, simulated s per wall s "
            f"({sw['jobs']} jobs / serial)",
            f"{sw['sim_s_per_wall_s']:.2f} / {sw['serial_sim_s_per_wall_s']:.2f}",
            f"×{sw['speedup']:.2f}",
        )

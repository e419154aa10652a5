"""The short summary table of a run: printed by ``sstt run`` and shown in ``report.md``."""

from __future__ import annotations

from sstt_mj.outputs import status


def summary_table(summary: dict) -> str:
    """The summary of :func:`sstt_mj.metrics.summarize` (plus motion and status) as text."""
    top = summary["rms_error_percent"]["top"]
    j = summary["interface_force"]
    c = summary["compatibility_percent"]
    st = summary["stroke"]
    m = summary["motion"]
    rows = []
    if summary.get("status") == status.UNSTABLE:
        rows.append(("STATUS", f"UNSTABLE, stopped at t = {summary['unstable_at_s']:.3f} s"))
    elif summary.get("status") == status.LIMITS_EXCEEDED:
        names = ", ".join(f"{e['name']} ({e['number']} {e['unit']})"
                          for e in summary.get("limits_exceeded", []))
        rows.append(("STATUS", f"LIMITS EXCEEDED: {names}"))
    elif "status" in summary:
        rows.append(("status", summary["status"]))
    rows += [
        ("motion", f"{m['name']} x {m['scale_factor']:.4f} (PGA {m['pga_g']:.3f} g, "
                   f"{m['duration_s']:.1f} s"
                   + (f" from {m['window']['start_s']:g} s" if m.get("window", {}).get(
                       "start_s") else "") + ")"),
        ("top-floor RMS error, displacement", f"{top['displacement']:.3f} %"),
        ("top-floor RMS error, velocity", f"{top['velocity']:.3f} %"),
        ("top-floor RMS error, acceleration", f"{top['acceleration']:.3f} %"),
        ("interface force J1 (delay)", f"{j['J1_ms']:.2f} ms"),
        ("interface force J2 (RMS)", f"{j['J2_percent']:.2f} %"),
        ("interface force J3 (peak)", f"{j['J3_percent']:.2f} %"),
        ("compatibility: experimental accel.", f"{c['experimental_acceleration']:.3g} %"),
        ("compatibility: computational accel.", f"{c['computational_acceleration']:.3g} %"),
        ("compatibility: interface force", f"{c['interface_force']:.3g} %"),
        ("stroke demand (peak)", f"{st['peak_mm']:.1f} mm of +-{st['limit_mm']:.0f} mm"
                                 + ("" if st["within_limit"] else "  << EXCEEDS STROKE")),
        ("valve command (peak)", (f"{summary['peaks']['command_v']:.1f} V"
                                  if "command_v" in summary.get("peaks", {}) else "-")),
        ("table demand (peak displacement)",
         f"{m['table_demand']['peak_displacement_m'] * 1e3:.1f} mm"),
    ]
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"  {a:<{w}}  {b}" for a, b in rows)

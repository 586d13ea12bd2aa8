"""The text ``pymunkbed sweep`` prints of a fluid's sweep: its table of points, the
u_mf line with its references, and the paper's conclusion as the sweep measured it."""

from __future__ import annotations

from .report import SweepResult


def table(result: SweepResult) -> str:
    """The short table and the u_mf line ``pymunkbed sweep`` prints."""
    lines = [
        f"{result.fluid}: {len(result.points)} point{'' if len(result.points) == 1 else 's'} "
        f"({result.computed} run, {result.reused} reused)",
        f"{'v_f m/s':>10} {'mean h m':>9} {'max h m':>9} {'dP Pa':>9}  fluidized  {'wall s':>6}",
    ]
    for p in result.points:
        fl = "?" if p["fluidized"] is None else ("yes" if p["fluidized"] else "no")
        mark = "" if p["kind"] == "grid" else " (refine)"
        lines.append(
            f"{p['fluid_velocity']:>10.6g} {p['mean_height']:>9.4f} {p['max_height']:>9.4f} "
            f"{p['pressure_drop']:>9.4g}  {fl:>9}  {p['wall_time_s']:>6.2f}{mark}"
        )
    lines.append(u_mf_line(result.report))
    for name, sp in (result.report.get("species") or {}).items():
        lo, hi = sp["u_mf_bracket"]
        where = (
            "none in the range"
            if hi is None
            else (f"<= {hi:.6g} m/s" if lo is None else f"{hi:.6g} m/s, bracket [{lo:.6g}, {hi:.6g}]")
        )
        lines.append(
            f"  species {name} (d = {sp['diameter']:.3g} m, rho_p = {sp['density']:g} kg/m3): u_mf = {where}"
            + (
                f" | Stokes v_t = {sp['stokes_terminal_velocity']:.4g} m/s"
                if sp["stokes_terminal_velocity"] is not None
                else ""
            )
            + (f" | Wen-Yu u_mf = {sp['wen_yu_u_mf']:.3g} m/s" if sp["wen_yu_u_mf"] is not None else "")
        )
    return "\n".join(lines)


def u_mf_line(r: dict) -> str:
    """``FLUID: u_mf = … (bed height) | from dP: u_mf = … | v_t … | Wen–Yu … | paper …``."""
    lo, hi = r["u_mf_bracket"]
    if hi is None:
        head = f"{r['fluid']}: u_mf = none ({r['verdict']})"
    elif lo is None:
        head = f"{r['fluid']}: u_mf <= {hi:.6g} m/s (fluidized at the lowest velocity)"
    else:
        head = f"{r['fluid']}: u_mf = {hi:.6g} m/s, bracket [{lo:.6g}, {hi:.6g}] from the bed height"
    up = r.get("u_mf_pressure")
    if up is None:
        why = (r.get("pressure_fit") or {}).get("why_null") or "no point reaches the bed-weight plateau"
        head += f" | from dP: u_mf = none ({why})"
    else:
        measured = r.get("pressure_plateau_measured")
        plateau = (
            f"measured plateau {measured:.4g} Pa"
            if measured is not None
            else f"bed weight {r['bed_weight_pressure']:.4g} Pa"
        )
        head += f" | from dP: u_mf = {up:.4g} m/s ({plateau})"
    vt = r["stokes_terminal_velocity"]
    paper = r["paper"]
    refs = f"Stokes v_t = {vt:.4g} m/s | Wen-Yu u_mf = {r['wen_yu_u_mf']:.3g} m/s"
    if paper.get("simulation") is not None:
        refs += f" | paper: {paper['simulation']:g} m/s simulated, {paper['experiment']:g} m/s measured"
    return f"{head} | {refs}"


def comparison_text(results: dict) -> str:
    """The paper's conclusion (liquid u_mf < gas u_mf) stated as this sweep measured it;
    ``results`` is fluid → :class:`SweepResult`. Empty without both fluids."""
    if "liquid" not in results or "gas" not in results:
        return ""
    lq, gs = results["liquid"].report, results["gas"].report
    sc = results["liquid"].scenario
    if sc is not None and getattr(sc, "drag", "stokes") != "stokes":
        # Bed drag laws: a gas bed of large particles bubbles rather than expands, so the
        # lab's measure, the pressure drop, is the one to compare.
        a, b = lq.get("u_mf_pressure"), gs.get("u_mf_pressure")
        if a is None or b is None:
            missing = "either fluid" if a is None and b is None else ("the liquid" if a is None else "the gas")
            return f"u_mf from ΔP: not reached for {missing}, so the paper's conclusion is not tested"
        verdict = "lower" if a < b else "not lower"
        return f"measured from ΔP: u_mf(liquid) = {a:.4g} m/s, u_mf(gas) = {b:.4g} m/s: liquid {verdict}" + (
            ", as the paper concludes" if verdict == "lower" else ", unlike the paper"
        )
    vmax = max(p["fluid_velocity"] for p in results["gas"].points)
    if lq["u_mf"] is None:
        return "liquid: not fluidized in the range, so the paper's conclusion is not tested"
    if gs["u_mf"] is None:
        return (
            f"measured: u_mf(liquid) = {lq['u_mf']:.4g} m/s < {vmax:g} m/s < u_mf(gas) "
            f"(the gas bed never fluidized up to {vmax:g} m/s; its Stokes v_t = "
            f"{gs['stokes_terminal_velocity']:.4g} m/s): liquid lower, as the paper concludes"
        )
    verdict = "lower" if lq["u_mf"] < gs["u_mf"] else "not lower"
    return f"measured: u_mf(liquid) = {lq['u_mf']:.4g} m/s, u_mf(gas) = {gs['u_mf']:.4g} m/s: liquid {verdict}" + (
        ", as the paper concludes" if verdict == "lower" else ", unlike the paper"
    )

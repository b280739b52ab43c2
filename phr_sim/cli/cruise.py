"""``phr cruise``: the range on one bottle three ways (the paper's arithmetic, the corrected count, the simulated walk)."""

from __future__ import annotations

import argparse
import math

from phr_sim import params as params_mod
from phr_sim.cli.common import (
    HelpFormatter,
    add_common,
    int_in,
    opt,
    print_json,
    print_table,
)
from phr_sim.errors import ParameterError


def add_parser(subs) -> None:
    """Register ``phr cruise`` on the subparsers ``subs``."""
    p = subs.add_parser("cruise", help="the range on one bottle: the paper's, the corrected count, the simulated walk", description="The range on one bottle: the paper's, the corrected count, the simulated walk.",
                          epilog="examples:\n  phr cruise\n  phr cruise --steps 20 --json\n  phr cruise --sensitivity --plot range.png\n  phr cruise --compare", formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("--steps", type=int_in("--steps", 1, 1000), default=10, help="steps of the simulated walk (default 10)")
    p.add_argument("--chamber", choices=["iso6358", "lag"], default="iso6358")
    p.add_argument("--sensitivity", action="store_true", help="add the sensitivity tables (re-optimises; ~10 s)")
    p.add_argument("--plot", metavar="PNG", help="with --sensitivity: write the range against body mass here")
    p.add_argument("--compare", action="store_true",
                   help="instead: the two ways to close the gait side by side (the robot with the thigh push and with the "
                        "coordinated thigh+knee push, and the closed-gait design), --steps steps each")
    p.set_defaults(run=command)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    from phr_sim.analysis import acceptance
    from phr_sim.analysis import cruise as analysis_cruise
    from phr_sim.optimal import stages as optimal_stages
    from phr_sim.report import figures as report_figures

    if args.compare:
        return _compare(args, params=params)
    if args.plot and not args.sensitivity:
        raise ParameterError("--plot draws the range against body mass of --sensitivity", value="--plot",
                             hint="phr cruise --sensitivity --plot range.png")
    if args.plot:
        from pathlib import Path

        from phr_sim.report.figures import check_output_dir

        check_output_dir(Path(args.plot).parent)
    results = optimal_stages.optimise_gait(params)
    out = analysis_cruise.cruise(params=params, steps=args.steps, chamber=args.chamber, results=results)
    if args.sensitivity:
        sens = analysis_cruise.sensitivity(params=params, results=results)
        out["sensitivity"] = sens
        if args.plot:
            out["figure"] = report_figures.plot_range_vs_mass(sens["mass"], args.plot)
    if args.json:
        print_json(out)
        return 0
    p, c, s, cmpd = out["paper"], out["corrected"], out["simulated"], out["comparison"]
    print_table(["count", "gas per step", "steps", "step (m)", "range (m)"], [
        ["paper (its arithmetic, as printed)", f"{p['gas_per_step_MPa_L']:g} MPa L", opt(p["steps"]), opt(p["step_length_m"]),
         opt(p["range_m"])],
        ["corrected, isothermal bottle", f"{c['gas_per_step_kg'] * 1e3:.3f} g", opt(c["steps"]), opt(c["step_length_m"]),
         opt(c["range_m"])],
        ["corrected, adiabatic bottle", f"{c['gas_per_step_kg'] * 1e3:.3f} g", opt(c["steps_adiabatic"]),
         opt(c["step_length_m"]), opt(c["range_adiabatic_m"])],
        ["corrected, as the valve applies it (levels + knee holds)", f"{c['as_applied']['gas_per_step_kg'] * 1e3:.3f} g",
         opt(c["as_applied"]["steps"]), opt(c["step_length_m"]), opt(c["as_applied"]["range_m"])],
        [f"simulated walk, {s['steps']} steps", f"{s['gas_per_step_kg'] * 1e3:.3f} g", "-", opt(s["step_length_m"]),
         opt(s["range_m"])],
    ])
    print("\ncorrections (each keeps the ones above it)")
    print_table(["correction", "range (m)"], [[x["what"], opt(x["range_m"])] for x in c["corrections"]])
    g = cmpd["gas"]
    print(f"\ngas per step: analytic {g['analytic_per_step_kg'] * 1e3:.3f} g, simulated {g['simulated_per_step_kg'] * 1e3:.3f} g "
          f"(ratio {g['ratio_simulated_to_analytic']:.2f}); strokes {g['simulated_strokes_per_step_kg'] * 1e3:.3f} g, "
          f"holds {g['simulated_holds_per_step_kg'] * 1e3:.3f} g")
    for r in g["reasons"]:
        print(f"- {r}")
    print(f"analytic as applied {g['as_applied_per_step_kg'] * 1e3:.3f} g: strokes at the applied levels "
          f"{g['analytic_at_applied_levels_per_step_kg'] * 1e3:.3f} g, knee holds at {g['knee_hold_MPa']:.2f} MPa "
          f"{g['analytic_holds_per_step_kg'] * 1e3:.3f} g")
    ratios = [(k, cmpd[f"range_simulated_to_{k}"]) for k in ("corrected", "as_applied")]
    print("simulated range / analytic: " + ", ".join(f"{k.replace('_', ' ')} {opt(r, '.2f')}" for k, r in ratios)
          + f" (agreement: within {acceptance.RANGE_TOLERANCE:.0%})")
    acc = s["gas_account_kg"]
    print(f"\nsimulated walk's gas (g): drawn {acc['drawn'] * 1e3:.3f} = stored {acc['stored'] * 1e3:.3f} + vented "
          f"{acc['vented'] * 1e3:.3f} + pushed back {acc['pushed'] * 1e3:.3f} - air drawn in {acc['air'] * 1e3:.3f} "
          f"(mass balance against the bottle {s['mass_balance_rel_error']:.1e} relative)")
    print_table(["step", "pushed back / drawn"],
                [[str(k + 1), opt(x, ".3f")] for k, x in enumerate(s["push_back_share_per_step"])]
                + [["walk", opt(s["push_back_share"], ".3f")]])
    print(f"\nsimulated gas at the kinematic step: {cmpd['range_at_kinematic_step_with_simulated_gas_m']:.1f} m")
    if cmpd["note"]:
        print(cmpd["note"])
    if "sensitivity" in out:
        sm = out["sensitivity"]["mass"]
        print("\nrange vs trunk mass (stage 4 re-optimised)")
        print_table(["mass_kg", "push_mean_MPa", "range_iso_m", "range_adiab_m", "note"],
               [[opt(a), opt(b / 1e6), _range(x), _range(y), note or ""] for a, b, x, y, note in
                zip(sm["mass_kg"], sm["push_mean_Pa"], sm["range_isothermal_m"], sm["range_adiabatic_m"], sm["notes"])])
        sb = out["sensitivity"]["bore"]
        print("\nrange vs bore (all stages re-optimised)")
        print_table(["bore_mm", "stage_means_MPa", "range_iso_m", "range_adiab_m", "note"],
               [[opt(a * 1e3), "/".join(f"{v / 1e6:.3f}" for v in b), _range(x), _range(y), note or ""] for a, b, x, y, note in
                zip(sb["bore_m"], sb["stage_means_Pa"], sb["range_isothermal_m"], sb["range_adiabatic_m"], sb["notes"])])
        su = out["sensitivity"]["supply"]
        print("\nrange vs supply")
        print_table(["input", "MPa", "range_iso_m", "range_adiab_m"],
               [["bottle fill", opt(a / 1e6), opt(x, ".1f"), opt(y, ".1f")] for a, x, y in
                zip(su["bottle_Pa"], su["bottle_range_isothermal_m"], su["bottle_range_adiabatic_m"])]
               + [["regulator outlet", opt(a / 1e6), opt(x, ".1f"), opt(y, ".1f")] for a, x, y in
                  zip(su["regulator_Pa"], su["regulator_range_isothermal_m"], su["regulator_range_adiabatic_m"])])
        if out.get("figure"):
            print(f"wrote {out['figure']}")
    return 0


def _range(x: float) -> str:
    """A sensitivity table's range (m): 'refused' where the robot cannot stand (the note says why)."""
    return "refused" if math.isnan(x) else opt(x, ".1f")


def _compare(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    """``--compare``: the walks of the two ways to close the gait, side by side (docs/closed-gait.md)."""
    from phr_sim.analysis import cruise as analysis_cruise
    from phr_sim.report import doc_tables

    if args.sensitivity or args.plot:
        raise ParameterError("--compare walks three robots; --sensitivity and --plot are for one", hint="phr cruise --sensitivity")
    robots = {"thigh push": params_mod.with_overrides(params, {"gait": {"push": "thigh"}}),
              "coordinated push": params_mod.with_overrides(params, {"gait": {"push": "thigh+knee"}}),
              "closed-gait design": params_mod.Params.load("closed_gait")}
    walks = {name: analysis_cruise.walk(None, args.steps, params=p, chamber=args.chamber).as_dict() for name, p in robots.items()}
    if args.json:
        print_json({"walks": walks})
    else:
        print(doc_tables.ways_to_close(walks), end="")
    return 0

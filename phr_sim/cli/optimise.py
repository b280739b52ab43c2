"""``phr optimise``: the minimum-pressure input of each gait stage (Sec. 7), by the Gauss pseudospectral method,
or (``--formulation valve``) the valve program that draws the least gas."""

from __future__ import annotations

import argparse

from phr_sim import params as params_mod
from phr_sim.cli.common import (
    HelpFormatter,
    add_common,
    add_regulators,
    finite_float,
    fmt,
    int_in,
    opt,
    print_json,
    print_table,
    regulator_option,
)
from phr_sim.errors import ParameterError
from phr_sim.params import MPA


#: Legendre-Gauss points of the pressure formulations (the valve formulation sets its own).
NODES = 20


def add_parser(subs) -> None:
    """Register ``phr optimise`` on the subparsers ``subs``."""
    p = subs.add_parser("optimise", help="minimum-pressure input of each gait stage (Sec. 7) by the Gauss pseudospectral method", description="Minimum-pressure input of each gait stage (Sec. 7) by the Gauss pseudospectral method.",
                          epilog="examples:\n  phr optimise\n  phr optimise --stage 4 --formulation min-time --p-max 0.5\n  phr optimise --stage 2 --tf 0.1 --plot figs\n  phr optimise --stage 2 --formulation valve\n  phr optimise --formulation valve --gait --regulators 3\n  phr optimise --formulation valve --gait --levels-MPa 0.15,0.55", formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("--stage", choices=["1", "2", "3", "4", "all"], default="all")
    p.add_argument("--formulation", choices=["paper", "rest-to-rest", "min-time", "valve"], default="paper",
                   help="valve: chamber pressures as states, the valve's actions and regulator levels as the answer (docs/gpm.md)")
    p.add_argument("--objective", choices=["gas", "pressure"], default="gas",
                   help="--formulation valve only: supply gas drawn, or the paper's integral of p^2")
    p.add_argument("--gait", action="store_true",
                   help="--formulation valve only: the gait's program on shared regulators (docs/gpm.md)")
    add_regulators(p, applies="--gait only")
    p.add_argument("--actuation", choices=["single", "double"], default="single")
    p.add_argument("--tf", type=finite_float("--tf", 1e-3, 10.0), help="final time, s (default: the paper's, moved into the feasible window)")
    p.add_argument("--p-min", type=finite_float("--p-min", 0.0, 100.0), metavar="MPA", help="lowest valve pressure, MPa (default 0.15)")
    p.add_argument("--p-max", type=finite_float("--p-max", 0.0, 100.0), metavar="MPA", help="highest valve pressure, MPa (default 0.8)")
    p.add_argument("--nodes", type=int_in("--nodes", 3, 200), default=NODES, help="Legendre-Gauss points (3-200)")
    p.add_argument("--omega-limit", type=finite_float("--omega-limit", 1e-3, 1e3), metavar="RAD_S", help="|omega| bound of Sec. 7 (off by default: it excludes every one-sided swing)")
    p.add_argument("--inertia", choices=["links", "paper"], default="links", help="the twin's links or the paper's lumped Sec. 7 bodies")
    p.add_argument("--plot", metavar="DIR", help="write the equivalents of Figs. 19-22 as PNG files into DIR")
    p.set_defaults(run=command)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    from phr_sim.analysis import claims as analysis_claims
    from phr_sim.optimal import stages as optimal_stages

    numbers = [1, 2, 3, 4] if args.stage == "all" else [int(args.stage)]
    regulators = regulator_option(args)
    if (args.gait or regulators) and args.formulation != "valve":
        raise ParameterError("--gait, --regulators and --levels-MPa apply to --formulation valve only", value=args.formulation)
    if regulators and not args.gait:
        given = args.regulators if args.regulators is not None else [p / MPA for p in args.levels_Pa]
        raise ParameterError(f"{regulators} applies to --gait only", value=f"{regulators} {given}")
    if args.formulation == "valve":
        return _valve(args, numbers, params=params)
    if args.objective != "gas":
        raise ParameterError("--objective applies to --formulation valve only", value=args.objective)
    if args.plot:
        from phr_sim.report import figures as report_figures

        report_figures.check_output_dir(args.plot)
    results = [
        optimal_stages.optimise(n, args.formulation, args.actuation, tf=args.tf,
                      p_min=None if args.p_min is None else args.p_min * 1e6,
                      p_max=None if args.p_max is None else args.p_max * 1e6,
                      nodes=args.nodes, omega_limit=args.omega_limit, params=params, inertia=args.inertia)
        for n in numbers
    ]
    claims = analysis_claims.paper_comparison(params=params, inertia=args.inertia) if args.stage == "all" else []
    files = report_figures.stage_figures(results, args.plot) if args.plot else []
    if args.json:
        print_json({"stages": [r.as_dict() for r in results],
                          "paper": [vars(c) for c in claims], "figures": files})
    else:
        rows = []
        for r in results:
            d = r.as_dict()
            if r.feasible:
                rows.append([d["stage"], d["joint"], "yes", fmt(d["tf_s"]), fmt(d["p_min_MPa"]), fmt(d["p_max_MPa"]),
                             fmt(d["p_mean_MPa"]), fmt(d["theta_end_deg"]), fmt(d["omega_end_rad_s"]),
                             fmt(d["arrival_speed_m_s"]), d["iterations"], d["note"]])
            else:
                rows.append([d["stage"], d["joint"], "NO", fmt(d["tf_s"]), "", "", "", "", "", "", 0, d["reason"]])
        print(f"formulation {args.formulation}, actuation {args.actuation}, {args.nodes} nodes")
        print_table(["stage", "joint", "feasible", "tf_s", "p_min_MPa", "p_max_MPa", "p_mean_MPa", "theta_end_deg",
                      "omega_end_rad_s", "arrival_m_s", "iter", "reason / note"], rows)
        if claims:
            print("\nthe paper's stage claims (Sec. 7)")
            print_table(["stage", "paper", "ours", "verdict", "reason"], [[c.stage, c.claim, c.ours, c.verdict, c.reason] for c in claims])
        for f in files:
            print(f"wrote {f}")
    return 0 if all(r.feasible for r in results) else 3


#: Options of the pressure formulations that the valve formulation does not take.
_NOT_VALVE = ("tf", "p_min", "p_max", "omega_limit", "plot")


def _valve(args: argparse.Namespace, numbers: list[int], *, params: params_mod.Params) -> int:
    """``--formulation valve``: each stage's valve program (:func:`phr_sim.optimal.valve_stage.optimise_valve`)."""
    from phr_sim.optimal import valve_stage

    given = [f"--{k.replace('_', '-')}" for k in _NOT_VALVE if getattr(args, k) is not None]
    given += ["--nodes"] if args.nodes != NODES else []
    if given or args.actuation != "single":
        raise ParameterError("option not taken by --formulation valve", value=", ".join(given or ["--actuation double"]),
                             hint="the valve program sets its own times and levels: the stage time is [gait] stage_times_s, "
                                  "the levels lie in [valve] p_min_Pa..p_max_Pa")
    if args.gait:
        if args.stage != "all" or args.inertia != "links":
            raise ParameterError("--gait optimises all four stages with the twin's links",
                                 value=" ".join(a for a, on in ((f"--stage {args.stage}", args.stage != "all"),
                                                                ("--inertia paper", args.inertia != "links")) if on))
        return _valve_gait(args, params=params)
    results = [valve_stage.optimise_valve(n, objective=args.objective, params=params, inertia=args.inertia) for n in numbers]
    if args.json:
        print_json({"stages": [r.as_dict() for r in results]})
        return 0 if all(r.feasible for r in results) else 3
    rows, actions = [], []
    for r in results:
        d = r.as_dict()
        if not r.feasible:
            rows.append([d["stage"], d["joint"], "NO", "", "", "", "", "", "", "", d["reason"]])
            continue
        prog = d["program"]
        rows.append([d["stage"], d["joint"], "yes", d["topology"], fmt(prog["regulators_MPa"][0]), fmt(d["brake_start_MPa"]),
                     fmt(d["t_stop_s"]), fmt(d["tf_s"]), fmt(d["arrival_speed_m_s"]), fmt(1e6 * d["gas_kg"]), fmt(d["solve_time_s"])])
        actions += [[d["stage"], a["port"], _legs(a), fmt(a["start_s"]), fmt(a["end_s"]), _connected(a)] for a in prog["actions"]]
    print(f"formulation valve, objective {args.objective}")
    print_table(["stage", "joint", "feasible", "topology", "level_MPa", "brake_start_MPa", "t_stop_s", "program_end_s",
                 "arrival_m_s", "gas_mg", "solve_s"], rows)
    print("(brake_start_MPa: the braking chamber's charge at the start, what the walk's program leaves in it)")
    if actions:
        print("\nthe valve programs (each action at least the valve's minimum action time; the last stays on)")
        print_table(["stage", "port", "legs", "start_s", "end_s", "connected to"], actions)
    return 0 if all(r.feasible for r in results) else 3


_ROLE_NAMES = {"f": "front", "m": "middle", "r": "rear"}


def _legs(action: dict) -> str:
    """The legs of the stage's tripod a valve action commands (its ``roles``), "all" for every one."""
    return ", ".join(_ROLE_NAMES[r] for r in action["roles"]) or "all"


def _connected(action: dict) -> str:
    return "atmosphere" if action["regulator"] is None else f"regulator {action['regulator']} at {fmt(action['level_MPa'])} MPa"


def _valve_gait(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    """``--formulation valve --gait``: the gait's program on shared regulators
    (:func:`phr_sim.optimal.valve_gait.optimise_valve_gait`), laid out in one step."""
    from phr_sim.gait import layout as gait_layout
    from phr_sim.pipeline import regulators_phrase

    gait, lay = gait_layout.valve_gait_plan(params=params, regulators=args.regulators, levels_Pa=args.levels_Pa,
                                            objective=args.objective, require=False)
    out = {"gait": gait.as_dict()}
    if lay is not None:
        out["program"] = gait_layout.step_program(lay, gait, params=params)
    if args.json:
        print_json(out)
        return 0 if gait.feasible else 3
    d = out["gait"]
    on = regulators_phrase(args.levels_Pa, args.regulators, params=params)
    print(f"formulation valve, the gait {on}, objective {args.objective}; searched in {fmt(d['solve_time_s'])} s")
    print_table(["regulators_MPa", "planned_gas_per_step_g", "infeasible because"],
                [[" / ".join(fmt(x) for x in c["regulators_MPa"]), opt(c["gas_per_step_g"]), c["infeasible"] or ""]
                 for c in d["candidates"]])
    if not gait.feasible:
        print(f"\ninfeasible: {gait.reason}")
        return 3
    prog = out["program"]
    print(f"\nchosen: {' / '.join(fmt(x) for x in prog['regulators_MPa'])} MPa, "
          f"{fmt(d['gas_per_step_g'])} g of gas per step in the stages and the landing knees' charge, a step of {fmt(prog['step_s'])} s")
    print_table(["stage", "action", "tripod", "chamber", "legs", "start_s", "end_s", "connected to"],
                [[a["stage"], a["action"], a["tripod"], a["chamber"], _legs(a), fmt(a["start_s"]), fmt(a["end_s"]), _connected(a)]
                 for a in prog["actions"]])
    print("\nholds: " + ", ".join(f"{k} {fmt(v)} MPa" for k, v in sorted(prog["holds_MPa"].items())))
    print("valves: " + "; ".join(prog["valves"]))
    return 0

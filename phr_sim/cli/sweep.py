"""``phr sweep``: walks over a grid and Monte Carlo draws of any parameters, on a Dask cluster."""

from __future__ import annotations

import argparse

from phr_sim import params as params_mod
from phr_sim.cli.common import (
    HelpFormatter,
    add_common,
    int_in,
    print_json,
    print_table,
)
from phr_sim.errors import ParameterError


def add_parser(subs) -> None:
    """Register ``phr sweep`` on the subparsers ``subs``."""
    p = subs.add_parser("sweep", help="walk a grid / Monte Carlo sweep of parameters on Dask; Parquet out",
                        description="Walk every case of a sweep spec (grid and Monte Carlo over any parameter) on a "
                                    "local Dask cluster or a running scheduler; one Parquet row per case. Finished "
                                    "cases are kept in the output folder and skipped when the sweep is run again.",
                        epilog="examples:\n  phr sweep --example > sweep.toml\n  phr sweep sweep.toml --workers 2\n"
                               "  phr sweep sweep.toml --scheduler tcp://10.0.0.5:8786 --out runs/mass",
                        formatter_class=HelpFormatter)
    add_common(p)
    p.add_argument("spec", nargs="?", metavar="SPEC.toml", help="the sweep spec (see --example)")
    p.add_argument("--example", action="store_true", help="print a commented example spec and exit")
    p.add_argument("--workers", type=int_in("--workers", 1, 256), default=1,
                   help="worker processes of the local Dask cluster (one thread each)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use a running Dask scheduler instead of a local cluster")
    p.add_argument("--limit", type=int_in("--limit", 1, 10**9), default=None, help="walk only the first N cases")
    p.add_argument("--out", metavar="DIR", default="sweep", help="output folder (cases/ and sweep.parquet)")
    p.set_defaults(run=command)


def command(args: argparse.Namespace, *, params: params_mod.Params) -> int:
    from phr_sim.analysis import sweep

    if args.example:
        print(sweep.EXAMPLE, end="")
        return 0
    if args.spec is None:
        raise ParameterError("phr sweep needs a spec file", hint="phr sweep --example prints one")
    spec = sweep.load_spec(args.spec)
    if spec.params and args.params:
        raise ParameterError("the sweep spec names its parameters and --params names others", value=(spec.params, args.params),
                             hint="drop --params, or the spec's params option")
    from distributed import Client, LocalCluster

    if args.scheduler:
        try:
            client = Client(args.scheduler, timeout="10s")
        except (OSError, ValueError, TimeoutError) as exc:
            raise ParameterError("cannot connect to the Dask scheduler", value=args.scheduler, allowed="a running scheduler's address",
                                 hint=f"{exc}; e.g. tcp://10.0.0.5:8786, or leave --scheduler out for a local cluster") from None
    else:
        client = Client(LocalCluster(n_workers=args.workers, threads_per_worker=1, dashboard_address=None))
    with client:
        r = sweep.run(spec, args.out, client, params=params, limit=args.limit)
    d = r.as_dict()
    if args.json:
        print_json(d)
        return 0
    print_table(["quantity", "value"], [["cases", d["cases"]], ["walked", d["walked"]], ["skipped (done before)", d["skipped"]],
                                        ["ended in an error (the error column)", d["failed"]],
                                        ["stage sets optimised", d["stage_sets"]], ["wall_s", f"{d['wall_s']:.1f}"],
                                        ["parquet", d["files"]["parquet"]]])
    return 0

"""The ``phr`` command: it parses, calls the library, and prints a table or ``--json``.

Each command lives in its own module (``phr_sim.cli.<command>``) with ``add_parser(subs)`` and
``command(args, *, params)``; the heavy modules (CasADi, MuJoCo, SciPy, matplotlib) are imported
inside ``command``, so ``phr --help`` and every bad-input exit stay fast.

Errors of phr-sim become one line on stderr and an exit code: 2 bad input, 3 an infeasible
problem, 4 an unstable simulation, 5 a solver that did not converge, 130 interrupted (143 on
SIGTERM). Anything else is a bug and says so (70).
"""

from __future__ import annotations

import sys
import traceback

from phr_sim import __version__
from phr_sim import params as params_mod
from phr_sim.cli import (
    check,
    cruise,
    kinematics,
    optimise,
    paper,
    replay,
    run,
    sweep,
    video,
    view,
    walk,
)
from phr_sim.cli.common import HelpFormatter, Parser, mujoco_gl_error
from phr_sim.errors import (
    Infeasible,
    NotConverged,
    ParameterError,
    PhrError,
    RecordError,
    UnstableSimulation,
)

EXIT_CODES = {ParameterError: 2, RecordError: 2, Infeasible: 3, UnstableSimulation: 4, NotConverged: 5}
#: The commands in the order ``phr --help`` lists them.
COMMANDS = (run, kinematics, optimise, replay, walk, cruise, check, sweep, paper, video, view)


def build_parser() -> Parser:
    """The ``phr`` parser with every command registered."""
    parser = Parser(prog="phr", description="Digital twin of a pneumatic hexapod robot (PHR): optimise the valve "
                                            "input of each gait stage, replay it in MuJoCo, walk, count the gas.",
                    epilog="Run 'phr COMMAND --help' for a command's options and examples.",
                    formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"phr-sim {__version__}")
    subs = parser.add_subparsers(dest="command", required=True, parser_class=Parser, metavar="COMMAND")
    for module in COMMANDS:
        module.add_parser(subs)
    parser.commands = subs.choices  # command -> its parser
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``phr`` on ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    try:
        parser = build_parser()
        argv = sys.argv[1:] if argv is None else list(argv)
        args, extra = parser.parse_known_args(argv)
        if extra:  # named by the parser they were given to: phr's before the command, else the command's
            before = set(argv[:argv.index(args.command)])
            (parser if before & set(extra) else parser.commands[args.command]).error(
                f"unrecognized arguments: {' '.join(extra)}")
        return args.run(args, params=params_mod.load(args.params))
    except KeyboardInterrupt:
        print("phr: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:  # --help, --version, or a signal that closed the logs (exit_on_signal)
        return exc.code if isinstance(exc.code, int) else 0
    except PhrError as exc:
        print(f"phr: error: {exc}", file=sys.stderr)
        return next((code for kind, code in EXIT_CODES.items() if isinstance(exc, kind)), 2)
    except RuntimeError as exc:
        if "MUJOCO_GL" not in str(exc):  # MuJoCo's import refuses an unknown OpenGL backend
            return _internal_error()
        print(f"phr: error: {mujoco_gl_error(exc)}", file=sys.stderr)
        return 2
    except Exception:
        return _internal_error()


def _internal_error() -> int:
    """The traceback of an exception the package did not expect, and what to do with it (exit 70)."""
    traceback.print_exc()
    print("phr: internal error: this is a bug in phr-sim; please report it with the command line and the traceback above",
          file=sys.stderr)
    return 70

"""The ``drake-grasp`` command line (also ``python -m drake_grasp``).

Subcommands (the README's synopsis lists every option; ``tests/test_readme.py`` checks it against ``--help``)::

    drake-grasp [--version] [--debug] COMMAND ...
    drake-grasp demo [--out DIR] [--quick] [--mu MU] [--no-sim] [--sim-duration S] [--matrices]
    drake-grasp analyze MODEL [--object BODY|KIND] [--object-model FILE] [--object-body BODY]
                              [--palm-body BODY] [--wrist fixed|free] [--mu MU] [--q0 JOINT=VALUE,...]
                              [--json] [--matrices] [--export FILE] [--export-subspaces FILE]
    drake-grasp simulate [MODEL] [--object BODY|KIND] [--object-model FILE] [--object-body BODY]
                                 [--palm-body BODY] [--wrist fixed|free] [--mu MU] [--q0 JOINT=VALUE,...]
                                 [--duration S] [--disturbance FX,FY,FZ] [--disturbance-start T]
                                 [--unknown-disturbance] [--meshcat] [--wait] [--record FILE.html]
                                 [--solve-skipping] [--min-normal-force N|auto]
                                 [--regulation-mode torque|wrench|switch] [--json]
    drake-grasp compare-solvers [--mu MU] [--json]
    drake-grasp evaluate [--num N] [--workers N] [--backend process|dask] [--scheduler ADDRESS] [--out FILE]
                         [--figure FILE.png] [--mu MU] [--sigma-position M] [--sigma-normal RAD] [--seed S] [--json]

MODEL is ``paper_hand``, ``three_finger_hand``, the path of a URDF/SDFormat file (then ``--object``
names the object's body), or a third-party hand of :data:`drake_grasp.hands.HAND_MODELS`
(``shadow_hand``, ``adroit_hand``; needs ``pip install "drake_grasp[hands]"``): then ``--object``
is the object to close the hand on (sphere, cylinder, box or an object model file whose body
``--object-body`` names), ``--wrist`` fixes or frees the wrist, and the hand is closed onto the
object (:func:`~drake_grasp.closing.close_hand`) before the analysis or the simulation.
Reports go to stdout, progress lines to stderr. Every failure prints one line
``drake-grasp: error: ...`` on stderr; the exit status is 1 for a user error,
2 for bad arguments, 3 when ``simulate`` lost the grasp, 130 on Ctrl-C.
Inputs and output paths are checked before the long work starts. ``--debug``
(before or after the subcommand) re-raises an error with its traceback and keeps
Drake's parser warnings (silenced otherwise while a third-party hand loads).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
import time
import warnings
from pathlib import Path

from drake_grasp.cli_commands import (
    EXIT_LOST,
    HAND_OBJECTS,  # noqa: F401  (defined here before the split)
    PROG,
    SimulationProgress,
    check_output_dir,
    cmd_analyze,
    cmd_evaluate,
    cmd_simulate,
    progress,
)
from drake_grasp.errors import ModelError, SimulationError, SolverUnavailableError

__all__ = ["EXIT_LOST", "SimulationProgress", "build_parser", "main"]

_USER_ERRORS = (ValueError, ModelError, OSError, SolverUnavailableError, SimulationError)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error: ``drake-grasp: error: ... (see 'drake-grasp demo --help')``."""

    def error(self, message):
        self.exit(2, f"{PROG}: error: {message} (see '{self.prog} --help')\n")


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("drake_grasp")
    except Exception:  # not installed (a bare checkout)
        return "unknown (not installed)"


# ---------------------------------------------------------------------------------------------------------------------
# argument types


def _vector3(text: str):
    parts = text.replace(" ", "").split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FX,FY,FZ (three numbers in N); got {text!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected FX,FY,FZ (three finite numbers in N); got {text!r}")
    return values


def _numbers(text: str):
    """An argparse type: comma-separated finite numbers (X,Y,Z [m], a size, a direction)."""
    try:
        values = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers; got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers; got {text!r}")
    return values


def _number(kind: str):
    """An argparse type: "positive" (a finite number > 0), "time" (finite, >= 0 [s]), "count" (an integer >= 1)
    "seed" (an integer >= 0) or "nonnegative" (finite, >= 0)."""
    convert, ok, what = {
        "positive": (float, lambda v: 0 < v < float("inf"), "a positive number"),
        "time": (float, lambda v: 0 <= v < float("inf"), "a time >= 0 [s]"),
        "count": (int, lambda v: v >= 1, "a positive integer"),
        "seed": (int, lambda v: v >= 0, "an integer >= 0"),
        "nonnegative": (float, lambda v: 0 <= v < float("inf"), "a finite number >= 0"),
    }[kind]

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not ok(value):
            raise argparse.ArgumentTypeError(f"expected {what}; got {text!r}")
        return value

    parse.__name__ = kind  # argparse names the type in its messages
    return parse


_positive, _nonnegative, _count, _seed = _number("positive"), _number("time"), _number("count"), _number("seed")
_at_least_zero = _number("nonnegative")


def _names(text: str) -> list:
    names = [n.strip() for n in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected comma-separated names; got {text!r}")
    return names


def _squeeze(text: str):
    """An argparse type: "auto" or a finite force >= 0 [N]."""
    if text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected 'auto' or a force >= 0 [N]; got {text!r}")
    return value


def _joint_values(text: str) -> dict:
    out = {}
    for item in filter(None, text.replace(" ", "").split(",")):
        name, sep, value = item.partition("=")
        try:
            if not (sep and name) or not math.isfinite(float(value)):
                raise ValueError
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected JOINT=VALUE,... (finite radians or metres); got {text!r}") \
                from None
        if name in out:
            raise argparse.ArgumentTypeError(f"joint {name!r} given twice in {text!r}")
        out[name] = float(value)
    if not out:
        raise argparse.ArgumentTypeError(f"expected JOINT=VALUE,... (radians or metres); got {text!r}")
    return out


# ---------------------------------------------------------------------------------------------------------------------
# the parser


_MODEL_HELP = ("paper_hand, three_finger_hand, a .urdf/.sdf file, or a third-party hand: shadow_hand, adroit_hand "
               '(pip install "drake_grasp[hands]"; its meshes are converted once into $DRAKE_GRASP_CACHE, else '
               "$XDG_CACHE_HOME/drake_grasp, else ~/.cache/drake_grasp)")


def _add_model_options(p, *, model_required: bool, mu_help: str, default_model: str | None = "paper_hand",
                       default_help: str = "%(default)s") -> None:
    if model_required:
        p.add_argument("model", help=_MODEL_HELP)
    else:
        p.add_argument("model", nargs="?", default=default_model, help=_MODEL_HELP + f" (default: {default_help})")
    p.add_argument("--object", default=None, metavar="BODY|KIND",
                   help="a URDF/SDF model: the name of the object's body (required for a model file); a third-party "
                        "hand: the object it is closed on, one of sphere (default), cylinder, box, or an object "
                        "model file (its body named by --object-body)")
    p.add_argument("--object-model", default=None, metavar="FILE",
                   help="a URDF/SDF model: an extra file holding the object")
    p.add_argument("--object-body", default=None, metavar="BODY",
                   help="a third-party hand with --object FILE: the object's body in that file")
    p.add_argument("--palm-body", default=None, metavar="BODY",
                   help="your own hand file (MJCF, URDF or SDF) as a third-party hand: its palm body; the hand is "
                        "imported (couplings, servos and torque limits, MuJoCo collision filters) and closed onto "
                        "--object like shadow_hand")
    p.add_argument("--object-in-palm", type=_numbers, default=None, metavar="X,Y,Z",
                   help="a third-party hand: the object centre in the palm frame [m] (X,Z: offsets on a Shadow-like "
                        "palm; a value starting with a minus goes after '=', not a space)")
    p.add_argument("--object-size", type=_numbers, default=None, metavar="R|R,L|LX,LY,LZ",
                   help="a third-party hand: the built-in object's size [m] (sphere radius, cylinder radius and "
                        "length, box sides)")
    p.add_argument("--object-mass", type=_positive, default=None, metavar="KG",
                   help="a third-party hand: the built-in object's mass [kg] (default 0.1)")
    p.add_argument("--palm-normal", type=_numbers, default=None, metavar="X,Y,Z",
                   help="--palm-body: the direction out of the palm face in the palm frame (default: the Shadow "
                        "palm's 0,-1,0); with --finger-axis the hand is posed palm up")
    p.add_argument("--finger-axis", type=_numbers, default=None, metavar="X,Y,Z",
                   help="--palm-body: the direction the fingers extend along in the palm frame (default 0,0,1)")
    p.add_argument("--wrist", choices=("fixed", "free"), default=None,
                   help="a third-party hand: weld the wrist joints so the palm is passive (fixed, the default) or "
                        "keep them actuated (free)")
    p.add_argument("--wrist-joints", type=_names, default=None, metavar="JOINT,...",
                   help="--palm-body: your hand file's wrist joints (the base joints behind the palm), welded "
                        "unless --wrist free (URDF/SDF: made fixed joints in drake_grasp's cached copy)")
    p.add_argument("--mu", type=_positive, default=None, help=mu_help)
    p.add_argument("--q0", type=_joint_values, default=None, metavar="JOINT=VALUE,...",
                   help="joint positions of the nominal configuration, on top of the model's")


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``drake-grasp``."""
    debug = argparse.ArgumentParser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="re-raise errors with their traceback")
    parser = _Parser(
        prog=PROG,
        description="Whole-hand grasp force analysis (Problems 2, 4, 5, 6 of the paper) on Drake.",
        epilog="Exit status: 0 ok, 1 user error, 2 bad arguments, 3 the simulated grasp was lost.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--debug", action="store_true", default=False, help="re-raise errors with their traceback")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    demo = sub.add_parser(
        "demo", parents=[debug], help="the paper's Section VI example end to end (report, figures, report.json)",
        description="The paper's Section VI example end to end: subspaces, (active) force closure, the friction "
                    "thresholds, Problems 4, 5, 6 and their iteration traces, and a closed-loop simulation of the "
                    "paper hand. Prints the report; writes the figures and report.json into --out.")
    demo.add_argument("--out", type=Path, default=Path("drake_grasp_out"), metavar="DIR",
                      help="output folder, created if missing (its parent must exist) (default: %(default)s)")
    demo.add_argument("--quick", action="store_true", help="coarser thresholds and a 0.5 s simulation")
    demo.add_argument("--mu", type=_positive, default=1.0,
                      help="friction coefficient of the analysis; the simulation keeps the model's "
                           "(default: %(default)s)")
    demo.add_argument("--no-sim", action="store_true", help="skip the closed-loop simulation")
    demo.add_argument("--sim-duration", type=_positive, default=None, metavar="S",
                      help="simulated time [s] (default 2, quick 0.5)")
    demo.add_argument("--matrices", action="store_true", help="write G, H and the four bases into report.json")

    ana = sub.add_parser(
        "analyze", parents=[debug], help="G, H, subspaces, closure and Problems 6/5 for a hand and object",
        description="Finds the contacts of a hand and object at the nominal configuration, builds G and H, splits "
                    "the contact-force space into its four subspaces, tests (active) force closure and Problem 2, "
                    "and solves Problems 6 and 5 against the object's weight. A third-party hand (shadow_hand, "
                    "adroit_hand) is first closed onto its object (closing time, touching and near contacts with "
                    "their distances, penetration); H then carries the joint couplings, and the coupled verdicts "
                    "(active closure margin, mu threshold, heaviest object held) are printed beside the uncoupled "
                    "ones, with the idle and coupled actuators named.")
    _add_model_options(ana, model_required=True,
                       mu_help="friction coefficient of the analysis (default: from the model's geometry)")
    ana.add_argument("--json", action="store_true", help="print JSON instead of text")
    ana.add_argument("--matrices", action="store_true", help="include G, H and the four bases (with --json)")
    ana.add_argument("--export", type=Path, default=None, metavar="FILE",
                     help="save the grasp (G, H, mu, limits, contacts) as .npz or MATLAB .mat")
    ana.add_argument("--export-subspaces", type=Path, default=None, metavar="FILE",
                     help="save the subspace bases as .npz or MATLAB .mat")

    sim = sub.add_parser(
        "simulate", parents=[debug], help="closed-loop simulation of the whole-hand grasp controller",
        description="Simulates the hand holding the object under WholeHandGraspController (SAP contact, 1 kHz "
                    "control unless --time-step or --contact-approximation say otherwise), optionally pushing the "
                    "object. Prints a verdict (held: drift < 1 mm and the "
                    "controller not reporting grasp_lost at the end, 'held, contacts opened' when some contacts "
                    f"stopped pushing for a while; else lost, exit status {EXIT_LOST}), the friction use after "
                    "the contact-onset transient, and the run's headline numbers. A third-party hand is first "
                    "closed onto its object; the controller's idle and coupled actuators are named.")
    _add_model_options(sim, model_required=False,
                       mu_help="friction coefficient the controller assumes, before its safety factor 1.5 "
                               "(default: from the model's geometry; the simulated contacts keep the model's)")
    sim.add_argument("--duration", type=_positive, default=2.0, metavar="S",
                     help="simulated time [s] (default: %(default)s)")
    sim.add_argument("--disturbance", type=_vector3, default=None, metavar="FX,FY,FZ",
                     help="a step force on the object [N], world frame")
    sim.add_argument("--disturbance-start", type=_nonnegative, default=None, metavar="T",
                     help="onset of the step [s] (default: 0.5, or a quarter of a shorter run)")
    sim.add_argument("--unknown-disturbance", action="store_true",
                     help="the controller is not told the disturbance")
    sim.add_argument("--meshcat", action="store_true", help="show the simulation in Meshcat")
    sim.add_argument("--record", type=Path, default=None, metavar="FILE.html",
                     help="write a self-contained Meshcat replay")
    sim.add_argument("--wait", action="store_true",
                     help="with --meshcat: keep the Meshcat server up after the run until Enter or Ctrl-C "
                          "(returns at once when stdin is not a terminal)")
    sim.add_argument("--solve-skipping", action="store_true",
                     help="keep the previous Problem 6 optimum while it is certified feasible and within 0.05 N / "
                          "0.005 N·m of the step's optimum; solve at least every 11 steps "
                          "(WholeHandGraspController's solve_skipping)")
    sim.add_argument("--min-normal-force", type=_squeeze, default=None, metavar="N|auto",
                     help="the controller's squeeze: a lower bound on every normal force [N] (default 0.5), or "
                          "'auto': 80%% of the largest one Problem 6 admits under the torque limits, which keeps the "
                          "contacts pressed against pushes the controller is not told of")
    sim.add_argument("--regulation-mode", choices=("torque", "wrench", "switch"), default=None,
                     help="how the pose regulation's restoring wrench reaches the hand (default switch: as "
                          "finger torque in quiet holds, through the force problems for 0.5 s after the object "
                          "moves faster than 1 cm/s or loses a contact; torque or wrench: always that way; "
                          "torque loses unknown upward pushes of 15 N and more that switch keeps)")
    sim.add_argument("--time-step", type=_positive, default=None, metavar="S",
                     help="the plant's time step [s] (default 0.001; the controller's period follows it)")
    sim.add_argument("--contact-approximation", choices=("sap", "similar", "lagged", "tamsi"), default=None,
                     help="the plant's discrete contact solver (default sap, the tested one)")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")

    cmp = sub.add_parser(
        "compare-solvers", parents=[debug], help="Clarabel, SCS, CSDP x Lorentz/LMI cones on Problems 4, 5, 6",
        description="Solves Problems 4, 5, 6 of the paper's example under every available solver, with the friction "
                    "cones as Lorentz cones and as 2x2 LMIs; prints the objective deviation from Clarabel-Lorentz, "
                    "iterations and solve times.")
    cmp.add_argument("--mu", type=_positive, default=1.0, help="friction coefficient (default: %(default)s)")
    cmp.add_argument("--json", action="store_true", help="print JSON instead of text")

    ev = sub.add_parser(
        "evaluate", parents=[debug], help="a perturbation study: closure, Problem 6 and active epsilon of many grasps",
        description="Perturbs a grasp's contact points and normals NUM times (the paper example's, or the grasp "
                    "of MODEL at its nominal configuration against the object's weight, as analyze finds it; a "
                    "third-party hand is closed onto its object first) and evaluates each grasp's closure margin, "
                    "Problem 6 cost and active epsilon (the least active wrench resistance over the 12 axis "
                    "directions), streamed to a table file (Parquet, or .npz without pyarrow), with a histogram "
                    "figure. Errors are recorded per grasp, not raised. Needs the scale extra for Dask and "
                    "Parquet: pip install \"drake_grasp[scale]\".")
    _add_model_options(ev, model_required=False, default_model=None,
                       default_help="the paper's Section VI example, as numbers",
                       mu_help="friction coefficient (default: 1.0 for the paper example, else from the model's "
                               "geometry)")
    ev.add_argument("--num", type=_count, default=10_000, help="number of perturbed grasps (default: %(default)s)")
    ev.add_argument("--workers", type=_count, default=1,
                    help="worker processes (default: %(default)s; with --scheduler the cluster's workers run)")
    ev.add_argument("--chunk-size", type=_count, default=64,
                    help="grasps per task, at most (default: %(default)s; smaller ones near the end)")
    ev.add_argument("--backend", choices=("process", "dask"), default="process",
                    help="process pool on this machine, or a dask.distributed cluster (default: %(default)s)")
    ev.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="with --backend dask: a running scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    ev.add_argument("--out", type=Path, default=None, metavar="FILE",
                    help="the table (.parquet or .npz; default: perturbations.parquet, or perturbations.npz "
                         "without pyarrow)")
    ev.add_argument("--figure", type=Path, default=None, metavar="FILE.png", help="write the histograms here")
    ev.add_argument("--sigma-position", type=_at_least_zero, default=2e-3, metavar="M",
                    help="std of the contact-point perturbation [m] (default: %(default)s)")
    ev.add_argument("--sigma-normal", type=_at_least_zero, default=0.05, metavar="RAD",
                    help="std of the normal perturbation [rad] (default: %(default)s)")
    ev.add_argument("--seed", type=_seed, default=0, help="random seed, an integer >= 0 (default: %(default)s)")
    ev.add_argument("--json", action="store_true", help="print the summary as JSON")
    return parser


# ---------------------------------------------------------------------------------------------------------------------
# subcommands (the long ones are in drake_grasp.cli_commands)


def _cmd_demo(args) -> int:
    check_output_dir(args.out, "--out")
    import matplotlib

    matplotlib.use("Agg")  # files only, no display needed
    from drake_grasp import report as rp
    from drake_grasp.figures import save_figures
    from drake_grasp.text import format_report

    out = Path(args.out)
    t0 = time.perf_counter()
    rep = rp.paper_report(args.mu, quick=args.quick, simulate=not args.no_sim, sim_duration=args.sim_duration,
                          progress=progress)
    progress(f"writing figures to {out}")
    out.mkdir(exist_ok=True)
    rep.figures = [str(Path(f)) for f in save_figures(rep, out)]
    rep.sections["meta"]["elapsed_s"] = time.perf_counter() - t0
    rep.save_json(out / "report.json", matrices=args.matrices)
    print(format_report(rep))
    print(f"  {out / 'report.json'}")
    return 0


def _cmd_compare(args) -> int:
    from drake_grasp import report as rp
    from drake_grasp.example import paper_example
    from drake_grasp.text import format_solver_comparison

    grasp, w_ext = paper_example(args.mu)
    cmp = rp.solver_comparison(grasp, w_ext, progress=None if args.json else progress)
    print(cmp.to_json() if args.json else format_solver_comparison(cmp))
    return 0


_COMMANDS = {"demo": _cmd_demo, "analyze": cmd_analyze, "simulate": cmd_simulate, "compare-solvers": _cmd_compare,
             "evaluate": cmd_evaluate}


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv=None) -> int:
    """Runs the command line; returns the exit status (0 ok, 1 user error, 2 bad arguments, 3 grasp lost)."""
    for stream in (sys.stdout, sys.stderr):  # an ASCII terminal (PYTHONIOENCODING=ascii, LANG=C) must not
        try:  # end a run on "N·m" or a user's "ü" in a path: such characters print escaped there
            stream.reconfigure(errors="backslashreplace")
        except (AttributeError, ValueError, OSError):  # a stream that is not a TextIOWrapper (pytest's capture)
            pass
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse printed its one-line error (or --help / --version)
        return int(exc.code) if isinstance(exc.code, int) else 2
    previous = warnings.showwarning
    if not args.debug:  # the library's warnings as the tool's own lines, not Python's file:line form
        warnings.showwarning = _show_warning
    try:
        return _run(args)
    finally:
        warnings.showwarning = previous


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"{PROG}: warning: {_one_line(message)}", file=sys.stderr if file is None else file)


class _Terminated(KeyboardInterrupt):
    """SIGTERM (a batch system's time limit, scancel, timeout) taken as Ctrl-C: the same partial table, one line."""


def _terminate(signum, frame):
    raise _Terminated


def _run(args) -> int:
    previous = None
    if threading.current_thread() is threading.main_thread():  # (a signal handler can only be set there)
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _COMMANDS[args.command](args)
    except BrokenPipeError:  # the reader went away (`drake-grasp ... | head`): stop quietly, as a shell tool does
        try:
            sys.stdout = open(os.devnull, "w")  # (else Python reports the pipe again at exit)
        except OSError:
            pass
        return 141
    except _USER_ERRORS as exc:
        if args.debug:
            raise
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, _Terminated) or isinstance(exc.__cause__, _Terminated)  # (simulate wraps it)
        where = f" ({str(exc).split(': ')[0]})" if str(exc).startswith("simulate(") else ""  # the time reached
        print(f"{PROG}: error: {'terminated (SIGTERM)' if terminated else 'interrupted'}{where}", file=sys.stderr)
        return 143 if terminated else 130
    except SystemExit as exc:  # Drake ends the process on some failed internal checks: one line, not an exit
        if args.debug:
            raise
        print(f"{PROG}: error: internal error (Drake stopped): {_one_line(exc)}", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug or a Drake failure: still one line unless --debug
        if args.debug:
            raise
        print(f"{PROG}: error: internal error ({type(exc).__name__}): {_one_line(exc)} "
              "(rerun with --debug for the traceback)", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The ``drake-grasp`` command line (also ``python -m drake_grasp``).

Subcommands (the README's synopsis lists every option; ``tests/test_readme.py`` checks it against ``--help``)::

    drake-grasp [--version] [--debug] COMMAND ...
    drake-grasp demo [--out DIR] [--quick] [--mu MU] [--no-sim] [--sim-duration S] [--matrices]
    drake-grasp analyze MODEL [--object BODY] [--object-model FILE] [--mu MU] [--q0 JOINT=VALUE,...] [--json]
                              [--matrices] [--export FILE] [--export-subspaces FILE]
    drake-grasp simulate [MODEL] [--object BODY] [--object-model FILE] [--mu MU] [--q0 JOINT=VALUE,...]
                                 [--duration S] [--disturbance FX,FY,FZ] [--disturbance-start T]
                                 [--unknown-disturbance] [--meshcat] [--record FILE.html] [--json]
    drake-grasp compare-solvers [--mu MU] [--json]

MODEL is ``paper_hand``, ``three_finger_hand`` or the path of a URDF/SDFormat file.
Reports go to stdout, progress lines to stderr. Every failure prints one line
``drake-grasp: error: ...`` on stderr; the exit status is 1 for a user error,
2 for bad arguments, 3 when ``simulate`` lost the grasp, 130 on Ctrl-C.
Inputs and output paths are checked before the long work starts. ``--debug``
(before or after the subcommand) re-raises an error with its traceback.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import sys
import time
from pathlib import Path

from drake_grasp.errors import ModelError, SolverUnavailableError

__all__ = ["EXIT_LOST", "SimulationProgress", "build_parser", "main"]

PROG = "drake-grasp"
EXIT_LOST = 3  # simulate: the grasp was lost
_USER_ERRORS = (ValueError, ModelError, OSError, SolverUnavailableError)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error: ``drake-grasp: error: ... (see 'drake-grasp demo --help')``."""

    def error(self, message):
        self.exit(2, f"{PROG}: error: {message} (see '{self.prog} --help')\n")


def _progress(message: str) -> None:
    print(f"[{PROG}] {message}", file=sys.stderr, flush=True)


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
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected FX,FY,FZ (three numbers in N); got {text!r}")
    return values


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number; got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number; got {text!r}")
    return value


def _nonnegative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a time >= 0 [s]; got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a time >= 0 [s]; got {text!r}")
    return value


def _joint_values(text: str) -> dict:
    out = {}
    for item in filter(None, text.replace(" ", "").split(",")):
        name, sep, value = item.partition("=")
        try:
            if not (sep and name):
                raise ValueError
            out[name] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected JOINT=VALUE,... (radians or metres); got {text!r}") from None
    if not out:
        raise argparse.ArgumentTypeError(f"expected JOINT=VALUE,... (radians or metres); got {text!r}")
    return out


# ---------------------------------------------------------------------------------------------------------------------
# the parser


def _add_model_options(p, *, model_required: bool, mu_help: str) -> None:
    if model_required:
        p.add_argument("model", help="paper_hand, three_finger_hand or a .urdf/.sdf file")
    else:
        p.add_argument("model", nargs="?", default="paper_hand",
                       help="paper_hand, three_finger_hand or a .urdf/.sdf file (default: %(default)s)")
    p.add_argument("--object", dest="object_body", default=None, metavar="BODY",
                   help="name of the object's body (required for a model file)")
    p.add_argument("--object-model", default=None, metavar="FILE", help="an extra file holding the object")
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
                    "and solves Problems 6 and 5 against the object's weight.")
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
                    "control), optionally pushing the object. Prints a verdict (held: drift < 1 mm and every "
                    f"contact kept; else lost, exit status {EXIT_LOST}), the friction use after the contact-onset "
                    "transient, and the run's headline numbers.")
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
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")

    cmp = sub.add_parser(
        "compare-solvers", parents=[debug], help="Clarabel, SCS, CSDP x Lorentz/LMI cones on Problems 4, 5, 6",
        description="Solves Problems 4, 5, 6 of the paper's example under every available solver, with the friction "
                    "cones as Lorentz cones and as 2x2 LMIs; prints the objective deviation from Clarabel-Lorentz, "
                    "iterations and solve times.")
    cmp.add_argument("--mu", type=_positive, default=1.0, help="friction coefficient (default: %(default)s)")
    cmp.add_argument("--json", action="store_true", help="print JSON instead of text")
    return parser


# ---------------------------------------------------------------------------------------------------------------------
# checks done before any long work


def _check_model(args) -> None:
    from drake_grasp.scene import BUILTIN_MODELS

    model = args.model
    if model not in BUILTIN_MODELS and not str(model).startswith("package://") and not Path(model).is_file():
        raise FileNotFoundError(f"model file not found: {model} (built-in models: {', '.join(BUILTIN_MODELS)})")
    extra = getattr(args, "object_model", None)
    if extra is not None and not str(extra).startswith("package://") and not Path(extra).is_file():
        raise FileNotFoundError(f"--object-model file not found: {extra}")


def _check_output_file(path: Path | None, option: str, suffixes=None) -> None:
    if path is None:
        return
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise ValueError(f"{option} {path}: expected a file ending in {' or '.join(suffixes)}")
    if path.is_dir():
        raise ValueError(f"{option} {path} is a directory; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"{option} {path}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise PermissionError(f"{option} {path}: not writable")


def _check_output_dir(path: Path, option: str) -> None:
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path} exists and is not a folder")
    parent = path.parent if str(path.parent) else Path(".")
    if not path.exists() and not parent.is_dir():
        raise FileNotFoundError(f"{option} {path}: its parent folder {parent} does not exist")
    if not os.access(path if path.exists() else parent, os.W_OK):
        raise PermissionError(f"{option} {path}: not writable")


# ---------------------------------------------------------------------------------------------------------------------
# subcommands


def _cmd_demo(args) -> int:
    _check_output_dir(args.out, "--out")
    import matplotlib

    matplotlib.use("Agg")  # files only, no display needed
    from drake_grasp import report as rp
    from drake_grasp.figures import save_figures
    from drake_grasp.text import format_report

    out = Path(args.out)
    t0 = time.perf_counter()
    rep = rp.paper_report(args.mu, quick=args.quick, simulate=not args.no_sim, sim_duration=args.sim_duration,
                          progress=_progress)
    _progress(f"writing figures to {out}")
    out.mkdir(exist_ok=True)
    rep.figures = [str(Path(f)) for f in save_figures(rep, out)]
    rep.sections["meta"]["elapsed_s"] = time.perf_counter() - t0
    rep.save_json(out / "report.json", matrices=args.matrices)
    print(format_report(rep))
    print(f"  {out / 'report.json'}")
    return 0


def _scene(args):
    from drake_grasp.scene import make_grasp_scene

    return make_grasp_scene(args.model, object_body=args.object_body, object_model=args.object_model, q0=args.q0)


def _cmd_analyze(args) -> int:
    _check_model(args)
    _check_output_file(args.export, "--export", (".npz", ".mat"))
    _check_output_file(args.export_subspaces, "--export-subspaces", (".npz", ".mat"))
    from drake_grasp import report as rp
    from drake_grasp.text import format_analysis

    scene = _scene(args)
    context = scene.create_context()
    grasp = scene.grasp(context, mu=args.mu)
    result = rp.analyze_grasp(grasp, scene.object_weight(context), name=f"{scene.model} / {scene.object_body.name()}")
    if args.export is not None:
        grasp.save(args.export)
    if args.export_subspaces is not None:
        result.subspaces.save(args.export_subspaces)
    if args.json:
        print(json.dumps(result.to_dict(matrices=args.matrices), indent=2))
        return 0
    print(format_analysis(result))
    if args.matrices:
        import numpy as np

        with np.printoptions(precision=4, suppress=True, linewidth=150, threshold=100_000):
            for name, value in (("G", grasp.G), ("H", grasp.H), *((f"V_{k}", getattr(result.subspaces, f"V_{k}"))
                                                                 for k in ("AO", "PO", "AI", "PI"))):
                print(f"{name} ({value.shape[0]}x{value.shape[1]}):\n{value}")
    for path in (args.export, args.export_subspaces):
        if path is not None:
            print(f"  saved {path}")
    return 0


class SimulationProgress:
    """A ``progress(simulated_time_s, wall_time_s)`` callback for :func:`~drake_grasp.simulation.simulate`.

    On a terminal it rewrites one line on stderr; otherwise it prints a line at every quarter of the run.
    """

    def __init__(self, duration: float, *, prefix: str = f"[{PROG}]   "):
        self.duration = float(duration)
        self.prefix = prefix
        self._next = 0.25

    def __call__(self, t: float, wall: float) -> None:
        stream = sys.stderr
        frac = min(1.0, t / self.duration) if self.duration > 0 else 1.0
        text = f"{self.prefix}simulated {t:.2f} of {self.duration:g} s ({100 * frac:3.0f} %), {wall:.1f} s wall"
        if stream.isatty():
            print("\r" + text, end="\n" if frac >= 1.0 else "", file=stream, flush=True)
        elif frac >= self._next - 1e-9:
            print(text, file=stream, flush=True)
            while self._next <= frac + 1e-9:
                self._next += 0.25


def _simulate_kwargs(args, simulate) -> dict:
    params = inspect.signature(simulate).parameters
    kwargs = {"object_body": args.object_body, "q0": args.q0}
    if "progress" in params:
        kwargs["progress"] = SimulationProgress(args.duration)
    if args.mu is not None:
        kwargs["controller"] = {"mu": args.mu}
    if args.object_model is not None:
        if "object_model" not in params:
            raise ValueError("simulate --object-model: this version's drake_grasp.simulation.simulate() cannot load "
                             "a separate object file; put the object into the model file (or use analyze)")
        kwargs["object_model"] = args.object_model
    return kwargs


def _cmd_simulate(args) -> int:
    try:
        from drake_grasp.simulation import simulate
    except ImportError as exc:
        raise ValueError(f"simulation is unavailable in this installation ({exc})") from exc
    _check_model(args)
    _check_output_file(args.record, "--record", (".html",))
    kwargs = _simulate_kwargs(args, simulate)
    from drake_grasp.export import to_jsonable
    from drake_grasp.report import simulation_extras, simulation_verdict
    from drake_grasp.text import format_simulation

    meshcat = None
    if args.meshcat or args.record is not None:
        from pydrake.geometry import StartMeshcat

        _progress("starting Meshcat")
        meshcat = StartMeshcat()
    disturbance = None
    if args.disturbance is not None:
        start = args.disturbance_start if args.disturbance_start is not None else min(0.5, args.duration / 4)
        disturbance = {"profile": "step", "force": args.disturbance, "start": start}
    _progress(f"simulating {args.model} for {args.duration:g} s (1 kHz control; about real time)")
    t0 = time.perf_counter()
    log = simulate(scene=args.model, duration=args.duration, disturbance=disturbance, meshcat=meshcat,
                   record=None if args.record is None else str(args.record),
                   known_disturbance=not args.unknown_disturbance, **kwargs)
    wall = time.perf_counter() - t0
    _progress(f"simulated {args.duration:g} s in {wall:.1f} s wall")
    verdict = simulation_verdict(log)
    result = {"scene": args.model, "duration_s": args.duration, "disturbance": disturbance,
              "known_disturbance": not args.unknown_disturbance, "wall_time_s": wall,
              "verdict": verdict.to_dict(), "summary": to_jsonable(log.summary()), "extras": simulation_extras(log),
              "record": None if args.record is None else str(args.record)}
    print(json.dumps(result, indent=2) if args.json else format_simulation(result))
    return 0 if verdict.held else EXIT_LOST


def _cmd_compare(args) -> int:
    from drake_grasp import report as rp
    from drake_grasp.example import paper_example
    from drake_grasp.text import format_solver_comparison

    grasp, w_ext = paper_example(args.mu)
    cmp = rp.solver_comparison(grasp, w_ext, progress=None if args.json else _progress)
    print(cmp.to_json() if args.json else format_solver_comparison(cmp))
    return 0


_COMMANDS = {"demo": _cmd_demo, "analyze": _cmd_analyze, "simulate": _cmd_simulate, "compare-solvers": _cmd_compare}


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv=None) -> int:
    """Runs the command line; returns the exit status (0 ok, 1 user error, 2 bad arguments, 3 grasp lost)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse printed its one-line error (or --help / --version)
        return int(exc.code) if isinstance(exc.code, int) else 2
    try:
        return _COMMANDS[args.command](args)
    except _USER_ERRORS as exc:
        if args.debug:
            raise
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug or a Drake failure: still one line unless --debug
        if args.debug:
            raise
        print(f"{PROG}: error: internal error ({type(exc).__name__}): {_one_line(exc)} "
              "(rerun with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

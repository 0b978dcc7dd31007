"""The ``drake-grasp`` command line (also ``python -m drake_grasp``).

Subcommands (the README's synopsis lists every option; ``tests/test_readme.py`` checks it against ``--help``)::

    drake-grasp [--version] [--debug] COMMAND ...
    drake-grasp demo [--out DIR] [--quick] [--mu MU] [--no-sim] [--sim-duration S] [--matrices]
    drake-grasp analyze MODEL [--object BODY|KIND] [--object-model FILE] [--object-body BODY] [--wrist fixed|free]
                              [--mu MU] [--q0 JOINT=VALUE,...] [--json] [--matrices] [--export FILE]
                              [--export-subspaces FILE]
    drake-grasp simulate [MODEL] [--object BODY|KIND] [--object-model FILE] [--object-body BODY] [--wrist fixed|free]
                                 [--mu MU] [--q0 JOINT=VALUE,...] [--duration S] [--disturbance FX,FY,FZ]
                                 [--disturbance-start T] [--unknown-disturbance] [--meshcat] [--wait]
                                 [--record FILE.html] [--json]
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
import contextlib
import importlib.util
import inspect
import json
import logging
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


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {text!r}")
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


HAND_OBJECTS = ("sphere", "cylinder", "box")
_HAND_EXTRA = ("gymnasium_robotics", "trimesh", "mujoco")  # the modules of the ``hands`` extra
_MODEL_HELP = ("paper_hand, three_finger_hand, a .urdf/.sdf file, or a third-party hand: shadow_hand, adroit_hand "
               '(pip install "drake_grasp[hands]")')


def _add_model_options(p, *, model_required: bool, mu_help: str) -> None:
    if model_required:
        p.add_argument("model", help=_MODEL_HELP)
    else:
        p.add_argument("model", nargs="?", default="paper_hand", help=_MODEL_HELP + " (default: %(default)s)")
    p.add_argument("--object", default=None, metavar="BODY|KIND",
                   help="a URDF/SDF model: the name of the object's body (required for a model file); a third-party "
                        "hand: the object it is closed on, one of sphere (default), cylinder, box, or an object "
                        "model file (its body named by --object-body)")
    p.add_argument("--object-model", default=None, metavar="FILE",
                   help="a URDF/SDF model: an extra file holding the object")
    p.add_argument("--object-body", default=None, metavar="BODY",
                   help="a third-party hand with --object FILE: the object's body in that file")
    p.add_argument("--wrist", choices=("fixed", "free"), default=None,
                   help="a third-party hand: weld the wrist joints so the palm is passive (fixed, the default) or "
                        "keep them actuated (free)")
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
                    "control), optionally pushing the object. Prints a verdict (held: drift < 1 mm and every "
                    f"contact kept; else lost, exit status {EXIT_LOST}), the friction use after the contact-onset "
                    "transient, and the run's headline numbers. A third-party hand is first closed onto its object; "
                    "the controller's idle and coupled actuators are named.")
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
        description="Perturbs the paper example's contact points and normals NUM times and evaluates each grasp's "
                    "closure margin, Problem 6 cost and active epsilon (the least active wrench resistance over the "
                    "12 axis directions), streamed to a table file (Parquet, or .npz without pyarrow), with a "
                    "histogram figure. Errors are recorded per grasp, not raised. Needs the scale extra for Dask "
                    "and Parquet: pip install \"drake_grasp[scale]\".")
    ev.add_argument("--num", type=_count, default=10_000, help="number of perturbed grasps (default: %(default)s)")
    ev.add_argument("--workers", type=_count, default=1, help="worker processes (default: %(default)s)")
    ev.add_argument("--backend", choices=("process", "dask"), default="process",
                    help="process pool on this machine, or a dask.distributed cluster (default: %(default)s)")
    ev.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="with --backend dask: a running scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    ev.add_argument("--out", type=Path, default=Path("perturbations.parquet"), metavar="FILE",
                    help="the table (.parquet or .npz; default: %(default)s)")
    ev.add_argument("--figure", type=Path, default=None, metavar="FILE.png", help="write the histograms here")
    ev.add_argument("--mu", type=_positive, default=1.0, help="friction coefficient (default: %(default)s)")
    ev.add_argument("--sigma-position", type=_positive, default=2e-3, metavar="M",
                    help="std of the contact-point perturbation [m] (default: %(default)s)")
    ev.add_argument("--sigma-normal", type=_positive, default=0.05, metavar="RAD",
                    help="std of the normal perturbation [rad] (default: %(default)s)")
    ev.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    ev.add_argument("--json", action="store_true", help="print the summary as JSON")
    return parser


# ---------------------------------------------------------------------------------------------------------------------
# checks done before any long work


def _is_hand(args) -> bool:
    from drake_grasp.hands import HAND_MODELS

    return args.model in HAND_MODELS


def _check_hand_extra(model: str) -> None:
    for module in _HAND_EXTRA:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            raise ModelError(f"{model} needs the hands extra (missing the package {module!r}): "
                             'pip install "drake_grasp[hands]"')


def _hand_options(args) -> dict:
    """make_hand_scene options of a third-party hand from --object, --object-body, --wrist (checked first)."""
    for option, value in (("--q0", args.q0), ("--object-model", args.object_model)):
        if value is not None:
            raise ValueError(f"{option} does not apply to a third-party hand ({args.model}): it is closed onto "
                             "its object by close_hand; give the object with --object sphere|cylinder|box|FILE")
    obj = "sphere" if args.object is None else args.object
    options = {"object": obj, "fix_wrist": args.wrist != "free"}
    if obj in HAND_OBJECTS:
        if args.object_body is not None:
            raise ValueError(f"--object-body names the body of an object file; --object {obj} is built in")
    else:
        if not Path(obj).is_file():
            raise FileNotFoundError(f"--object for {args.model}: expected one of {', '.join(HAND_OBJECTS)} or an "
                                    f"object model file; {obj!r} is neither (a body name applies to URDF/SDF models)")
        if args.object_body is None:
            raise ValueError(f"--object {obj}: name the object's body in that file with --object-body BODY")
        options["object_body"] = args.object_body
    _check_hand_extra(args.model)
    return options


def _check_model(args) -> None:
    from drake_grasp.scene import BUILTIN_MODELS

    model = args.model
    if _is_hand(args):
        _hand_options(args)
        return
    for option, value in (("--wrist", getattr(args, "wrist", None)), ("--object-body", args.object_body)):
        if value is not None:
            raise ValueError(f"{option} applies to a third-party hand (shadow_hand, adroit_hand), not {model}")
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

    return make_grasp_scene(args.model, object_body=args.object, object_model=args.object_model, q0=args.q0)


@contextlib.contextmanager
def _quiet_drake(keep: bool):
    """Drake's parser warnings (hundreds for a MuJoCo hand: unsupported tags) silenced unless ``keep``."""
    import pydrake.common  # noqa: F401  (its logger hook first, so the level reaches C++ spdlog)

    logger = logging.getLogger("drake")
    level = logger.level
    if not keep:
        logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _closed_hand(args):
    """(scene, ClosedGrasp) of a third-party hand closed onto its object."""
    from drake_grasp.closing import close_hand
    from drake_grasp.scene import make_grasp_scene

    options = _hand_options(args)
    _progress(f"loading {args.model} with {options['object']} (wrist {'fixed' if options['fix_wrist'] else 'free'})")
    scene = make_grasp_scene(args.model, **options)
    _progress(f"closing {args.model} onto {options['object']}")
    closed = close_hand(scene)
    _progress(f"closed in {closed.time_s:.2f} s ({closed.iterations} iterations), {len(closed.contacts)} contacts")
    return scene, closed, options


def _print_matrices(grasp, subspaces) -> None:
    import numpy as np

    with np.printoptions(precision=4, suppress=True, linewidth=150, threshold=100_000):
        for name, value in (("G", grasp.G), ("H", grasp.H), *((f"V_{k}", getattr(subspaces, f"V_{k}"))
                                                             for k in ("AO", "PO", "AI", "PI"))):
            print(f"{name} ({value.shape[0]}x{value.shape[1]}):\n{value}")


def _analyze_hand(args) -> int:
    from drake_grasp.hand_analysis import analyze_hand
    from drake_grasp.text import format_hand_analysis

    with _quiet_drake(args.debug):
        scene, closed, _ = _closed_hand(args)
        result = analyze_hand(scene, closed, mu=args.mu)
    grasp, sub = result.analysis.grasp, result.analysis.subspaces
    if args.export is not None:
        grasp.save(args.export)
    if args.export_subspaces is not None:
        sub.save(args.export_subspaces)
    if args.json:
        print(json.dumps(result.to_dict(matrices=args.matrices), indent=2))
        return 0
    print(format_hand_analysis(result))
    if args.matrices:
        _print_matrices(grasp, sub)
    for path in (args.export, args.export_subspaces):
        if path is not None:
            print(f"  saved {path}")
    return 0


def _cmd_analyze(args) -> int:
    _check_model(args)
    _check_output_file(args.export, "--export", (".npz", ".mat"))
    _check_output_file(args.export_subspaces, "--export-subspaces", (".npz", ".mat"))
    if _is_hand(args):
        return _analyze_hand(args)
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
        _print_matrices(grasp, result.subspaces)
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
    kwargs = {"object_body": args.object, "q0": args.q0}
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


def _hand_for_simulation(args, simulate, kwargs) -> dict:
    """Closes a third-party hand, points ``kwargs`` at the closed grasp; returns the result's "hand" section."""
    from drake_grasp.couplings import coupled_grasp
    from drake_grasp.hand_analysis import closing_summary, contact_summary, coupled_actuators
    from drake_grasp.hands import find_hand_contacts

    if "scene_options" not in inspect.signature(simulate).parameters:
        raise ValueError(f"simulate {args.model}: this version's drake_grasp.simulation.simulate() takes no "
                         "scene_options (third-party hands)")
    scene, closed, options = _closed_hand(args)
    context = scene.create_context()
    report = find_hand_contacts(scene.plant, context, scene.object_body)
    # The controller's rule: an actuator is idle when its row of the coupled H is zero at the grasp.
    cg = coupled_grasp(scene.plant, context, scene.object_body, couplings=scene.couplings, contacts=report.touching)
    kwargs.update(object_body=options.pop("object_body", None), q0=scene.q0, scene_options=options)
    return {"object": closed.object, "wrist": "fixed" if options["fix_wrist"] else "free",
            "closing": closing_summary(closed), "contacts": contact_summary(report),
            "idle_actuators": list(cg.idle_actuators),
            "coupled_actuators": list(coupled_actuators(scene.plant, scene.couplings))}


def _cmd_simulate(args) -> int:
    try:
        from drake_grasp.simulation import simulate
    except ImportError as exc:
        raise ValueError(f"simulation is unavailable in this installation ({exc})") from exc
    _check_model(args)
    _check_output_file(args.record, "--record", (".html",))
    hand = _is_hand(args)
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
    with _quiet_drake(args.debug or not hand):
        hand_section = _hand_for_simulation(args, simulate, kwargs) if hand else None
        pace = "" if hand else "; about real time"  # the Shadow hand's loop runs at about a quarter of it
        _progress(f"simulating {args.model} for {args.duration:g} s (1 kHz control{pace})")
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
    if hand_section is not None:
        for key in ("idle_actuators", "coupled_actuators"):  # the controller's own lists, when the log has them
            if getattr(log, key, None) is not None:
                hand_section[key] = to_jsonable(list(getattr(log, key)))
        result["hand"] = hand_section
    print(json.dumps(result, indent=2) if args.json else format_simulation(result))
    if meshcat is not None and args.meshcat and args.wait:
        from drake_grasp.views import wait_for_user

        wait_for_user(meshcat)
    return 0 if verdict.held else EXIT_LOST


def _cmd_compare(args) -> int:
    from drake_grasp import report as rp
    from drake_grasp.example import paper_example
    from drake_grasp.text import format_solver_comparison

    grasp, w_ext = paper_example(args.mu)
    cmp = rp.solver_comparison(grasp, w_ext, progress=None if args.json else _progress)
    print(cmp.to_json() if args.json else format_solver_comparison(cmp))
    return 0


def _cmd_evaluate(args) -> int:
    from drake_grasp.export import to_jsonable
    from drake_grasp.perturbation import evaluate_perturbations

    _check_output_file(args.out, "--out", (".parquet", ".npz"))
    _check_output_file(args.figure, "--figure", (".png", ".pdf", ".svg"))
    if args.scheduler is not None and args.backend != "dask":
        raise ValueError("--scheduler needs --backend dask")
    client = None
    if args.backend == "dask" and args.scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError as exc:
            raise ValueError('the dask backend needs the scale extra: pip install "drake_grasp[scale]"') from exc
        client = Client(args.scheduler, timeout="10s")
    _progress(f"evaluating {args.num} perturbed grasps on {args.workers} worker(s), backend {args.backend}")
    try:
        summary = evaluate_perturbations(args.num, args.workers, args.backend, str(args.out),
                                         None if args.figure is None else str(args.figure), mu=args.mu,
                                         sigma_position=args.sigma_position, sigma_normal=args.sigma_normal,
                                         seed=args.seed, progress=not args.json, client=client)
    finally:
        if client is not None:
            client.close()
    if args.json:
        print(json.dumps(to_jsonable(summary), indent=2))
        return 0
    stats = summary["stats"]
    print(f"{args.num} perturbed grasps of the paper example (sigma {args.sigma_position:g} m, "
          f"{args.sigma_normal:g} rad) -> {args.out}")
    print(f"  in force closure: {stats['closed_fraction']:.1%}; Problem 6 feasible: "
          f"{stats['problem6_feasible_fraction']:.1%}")
    for key, label in (("closure_margin", "closure margin"), ("problem6_cost", "Problem 6 cost [N*m]"),
                       ("active_epsilon", "active epsilon [N]")):
        st = stats[key]
        print(f"  {label:22s} median {st['median']:.4g}  (5-95 %: {st['p05']:.4g} .. {st['p95']:.4g}; "
              f"{st['finite']} finite)")
    for key in ("errors", "num_errors"):
        if key in summary:
            print(f"  errors recorded: {summary[key] if isinstance(summary[key], int) else len(summary[key])}")
            break
    if "figure" in summary:
        print(f"  figure: {summary['figure']}")
    return 0


_COMMANDS = {"demo": _cmd_demo, "analyze": _cmd_analyze, "simulate": _cmd_simulate, "compare-solvers": _cmd_compare,
             "evaluate": _cmd_evaluate}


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

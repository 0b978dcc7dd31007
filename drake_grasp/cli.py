"""The ``drake-grasp`` command line (also ``python -m drake_grasp``).

Subcommands::

    drake-grasp demo [--out DIR] [--quick] [--mu MU] [--no-sim]
    drake-grasp analyze MODEL --object BODY [--mu MU] [--json]
    drake-grasp simulate MODEL [--duration S] [--disturbance FX,FY,FZ] [--unknown-disturbance]
                               [--meshcat] [--record FILE.html] [--json]
    drake-grasp compare-solvers [--mu MU] [--json]

MODEL is ``paper_hand``, ``three_finger_hand`` or the path of a URDF/SDFormat file.
Reports go to stdout, progress lines to stderr. A user error prints one line
``drake-grasp: error: ...`` on stderr and exits with status 1 (``--debug``
re-raises it with its traceback); bad arguments exit with argparse's status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from drake_grasp.errors import ModelError, SolverUnavailableError

__all__ = ["main", "build_parser"]

PROG = "drake-grasp"
_USER_ERRORS = (ValueError, ModelError, FileNotFoundError, SolverUnavailableError)


def _progress(message: str) -> None:
    print(f"[{PROG}] {message}", file=sys.stderr, flush=True)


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
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number; got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``drake-grasp``."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Whole-hand grasp force analysis (Problems 2, 4, 5, 6 of the paper) on Drake.",
    )
    parser.add_argument("--debug", action="store_true", help="re-raise errors with their traceback")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    demo = sub.add_parser("demo", help="the paper's Section VI example end to end (report, figures, report.json)")
    demo.add_argument("--out", type=Path, default=Path("drake_grasp_out"), help="output folder (default: %(default)s)")
    demo.add_argument("--quick", action="store_true", help="coarser thresholds and a 0.5 s simulation")
    demo.add_argument("--mu", type=_positive, default=1.0, help="friction coefficient (default: %(default)s)")
    demo.add_argument("--no-sim", action="store_true", help="skip the closed-loop simulation")
    demo.add_argument("--sim-duration", type=_positive, default=None, help="simulated time [s] (default 2, quick 0.5)")

    ana = sub.add_parser("analyze", help="G, H, subspaces, closure and Problems 6/5 for a hand and object")
    ana.add_argument("model", help="paper_hand, three_finger_hand or a .urdf/.sdf file")
    ana.add_argument("--object", dest="object_body", default=None,
                     help="name of the object's body (required for a model file)")
    ana.add_argument("--object-model", default=None, help="an extra file holding the object")
    ana.add_argument("--mu", type=_positive, default=None, help="friction coefficient (default: from the model)")
    ana.add_argument("--json", action="store_true", help="print JSON instead of text")

    sim = sub.add_parser("simulate", help="closed-loop simulation of the whole-hand grasp controller")
    sim.add_argument("model", nargs="?", default="paper_hand", help="scene (default: %(default)s)")
    sim.add_argument("--object", dest="object_body", default=None, help="object body (for a model file)")
    sim.add_argument("--duration", type=_positive, default=2.0, help="simulated time [s] (default: %(default)s)")
    sim.add_argument("--disturbance", type=_vector3, default=None, metavar="FX,FY,FZ",
                     help="force on the object [N], world frame")
    sim.add_argument("--disturbance-start", type=float, default=None, metavar="T",
                     help="onset of the (step) disturbance [s] (default: 0.5, or a quarter of a shorter run)")
    sim.add_argument("--unknown-disturbance", action="store_true",
                     help="the controller is not told the disturbance")
    sim.add_argument("--meshcat", action="store_true", help="show the simulation in Meshcat")
    sim.add_argument("--record", type=Path, default=None, metavar="FILE.html",
                     help="write a self-contained Meshcat replay")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")

    cmp = sub.add_parser("compare-solvers", help="Clarabel, SCS, CSDP x Lorentz/LMI cones on Problems 4, 5, 6")
    cmp.add_argument("--mu", type=_positive, default=1.0, help="friction coefficient (default: %(default)s)")
    cmp.add_argument("--json", action="store_true", help="print JSON instead of text")
    return parser


# ---------------------------------------------------------------------------------------------------------------------
# subcommands


def _cmd_demo(args) -> int:
    import matplotlib

    matplotlib.use("Agg")  # files only, no display needed
    from drake_grasp import report as rp
    from drake_grasp.figures import save_figures

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rep = rp.paper_report(args.mu, quick=args.quick, simulate=not args.no_sim, sim_duration=args.sim_duration,
                          progress=_progress)
    _progress(f"writing figures to {out}")
    figures = save_figures(rep, out)
    rep["figures"] = [str(Path(f)) for f in figures]
    rep["meta"]["elapsed_s"] = time.perf_counter() - t0
    rp.save_report_json(rep, out / "report.json")
    print(rp.format_report(rep))
    print(f"  {out / 'report.json'}")
    return 0


def _object_weight(scene, context):
    """The object's weight as [torque; force] about its frame origin, in W."""
    import numpy as np

    plant, body = scene.plant, scene.object_body
    plant_context = scene.plant_context(context)
    X_WO = plant.EvalBodyPoseInWorld(plant_context, body)
    p_OoOcm_W = X_WO.rotation().matrix() @ body.CalcCenterOfMassInBodyFrame(plant_context)
    f_W = body.get_mass(plant_context) * np.asarray(plant.gravity_field().gravity_vector())
    return np.concatenate([np.cross(p_OoOcm_W, f_W), f_W])


def _check_model(model: str) -> None:
    from drake_grasp.scene import BUILTIN_MODELS

    if model not in BUILTIN_MODELS and not str(model).startswith("package://") and not Path(model).exists():
        raise FileNotFoundError(f"model file not found: {model} (built-in models: {', '.join(BUILTIN_MODELS)})")


def _cmd_analyze(args) -> int:
    from drake_grasp import report as rp
    from drake_grasp.scene import make_grasp_scene

    _check_model(args.model)
    scene = make_grasp_scene(args.model, object_body=args.object_body, object_model=args.object_model)
    context = scene.create_context()
    grasp = scene.grasp(context, mu=args.mu)
    w_ext = _object_weight(scene, context)
    result = rp.analyze_grasp(grasp, w_ext, name=f"{scene.model} / {scene.object_body.name()}")
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(rp.format_analysis(result))
    return 0


def _cmd_simulate(args) -> int:
    try:
        from drake_grasp.simulation import simulate
    except ImportError as exc:
        raise ValueError(f"simulation is unavailable in this installation ({exc})") from exc
    from drake_grasp.report import format_simulation_summary, simulation_extras
    from drake_grasp.traces import _to_jsonable

    _check_model(args.model)
    meshcat = None
    if args.meshcat or args.record is not None:
        from pydrake.geometry import StartMeshcat

        _progress("starting Meshcat")
        meshcat = StartMeshcat()
    disturbance = None
    if args.disturbance is not None:
        start = args.disturbance_start if args.disturbance_start is not None else min(0.5, args.duration / 4)
        disturbance = {"profile": "step", "force": args.disturbance, "start": start}
    _progress(f"simulating {args.model} for {args.duration:g} s")
    t0 = time.perf_counter()
    log = simulate(scene=args.model, object_body=args.object_body, duration=args.duration, disturbance=disturbance,
                   meshcat=meshcat,
                   record=None if args.record is None else str(args.record),
                   known_disturbance=not args.unknown_disturbance)
    summary = _to_jsonable(log.summary())
    extras = simulation_extras(log)
    wall = time.perf_counter() - t0
    if args.json:
        print(json.dumps({"scene": args.model, "duration_s": args.duration, "disturbance": disturbance,
                          "known_disturbance": not args.unknown_disturbance, "wall_time_s": wall,
                          "summary": summary, "extras": extras}, indent=2))
    else:
        print(f"Closed-loop simulation of {args.model}: {args.duration:g} s in {wall:.1f} s wall"
              + (f", push {disturbance['force']} N from t = {disturbance['start']:g} s "
                 f"({'unknown' if args.unknown_disturbance else 'known'} to the controller)" if disturbance else ""))
        print("\n".join(format_simulation_summary(summary, extras)))
        if args.record is not None:
            print(f"  replay: {args.record}")
    return 0


def _cmd_compare(args) -> int:
    from drake_grasp import report as rp
    from drake_grasp.example import paper_example

    grasp, w_ext = paper_example(args.mu)
    cmp = rp.solver_comparison(grasp, w_ext, progress=None if args.json else _progress)
    if args.json:
        print(json.dumps(cmp, indent=2))
    else:
        print(rp.format_solver_comparison(cmp))
    return 0


_COMMANDS = {"demo": _cmd_demo, "analyze": _cmd_analyze, "simulate": _cmd_simulate, "compare-solvers": _cmd_compare}


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text


def main(argv=None) -> int:
    """Runs the command line; returns the exit status (0 ok, 1 user error, 2 bad arguments)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return int(exc.code) if isinstance(exc.code, int) else 2
    try:
        return _COMMANDS[args.command](args)
    except _USER_ERRORS as exc:
        if args.debug:
            raise
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The long ``drake-grasp`` subcommands (analyze, simulate, evaluate) and the checks run before them.

:mod:`drake_grasp.cli` holds the parser, ``main`` and the short commands; it calls
:func:`cmd_analyze`, :func:`cmd_simulate` and :func:`cmd_evaluate` with the parsed
``argparse.Namespace``. Each returns the exit status (0 ok, :data:`EXIT_LOST` when a simulated
grasp was lost) and raises ``ValueError``/``ModelError``/``OSError`` for a user error, which
``main`` prints as one line. Inputs and output paths are checked before the long work starts.
Reports go to stdout, progress lines (:func:`progress`) to stderr.
"""

from __future__ import annotations

import contextlib
import importlib.util
import inspect
import json
import logging
import os
import sys
import time
from pathlib import Path

from drake_grasp.errors import ModelError, check_output_path

__all__ = ["EXIT_LOST", "HAND_OBJECTS", "PROG", "SimulationProgress", "check_output_dir", "check_output_file",
           "cmd_analyze", "cmd_evaluate", "cmd_simulate", "progress"]

PROG = "drake-grasp"
EXIT_LOST = 3  # simulate: the grasp was lost
HAND_OBJECTS = ("sphere", "cylinder", "box")
_HAND_EXTRA = ("gymnasium_robotics", "trimesh", "mujoco")  # the modules of the ``hands`` extra


def progress(message: str) -> None:
    """Prints ``[drake-grasp] message`` on stderr (reports go to stdout)."""
    print(f"[{PROG}] {message}", file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------------------------------
# checks done before any long work


def _is_hand(args) -> bool:
    """A built-in third-party hand, or a user's hand file given with --palm-body."""
    from drake_grasp.hands import HAND_MODELS

    return args.model in HAND_MODELS or getattr(args, "palm_body", None) is not None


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
    if args.q0 is not None:
        raise ValueError(f"--q0 does not apply to a third-party hand ({args.model}): its grasp configuration comes "
                         "from close_hand, which closes the hand onto its object (in Python, pass q0 to "
                         "make_grasp_scene or grasp_positions to the controller)")
    if args.object_model is not None:
        raise ValueError(f"--object-model does not apply to a third-party hand ({args.model}): give the object with "
                         "--object sphere|cylinder|box|FILE (and --object-body for a file)")
    obj = "sphere" if args.object is None else args.object
    options = {"object": obj, "fix_wrist": args.wrist != "free"}
    for flag in ("object_in_palm", "object_size", "object_mass", "palm_normal", "finger_axis"):
        value = getattr(args, flag, None)
        if value is not None:
            options[flag] = value[0] if flag == "object_size" and len(value) == 1 else value
    if getattr(args, "palm_body", None) is not None:
        from drake_grasp.hands import HAND_MODELS
        from drake_grasp.scene import BUILTIN_MODELS

        if args.model in HAND_MODELS or args.model in BUILTIN_MODELS:
            raise ValueError(f"--palm-body is for your own hand file; {args.model} knows its palm")
        if not Path(args.model).is_file():
            raise FileNotFoundError(f"hand file not found: {args.model}")
        if args.wrist is not None and args.wrist_joints is None:
            raise ValueError("--wrist with --palm-body needs --wrist-joints JOINT,... (the hand file's wrist joints; "
                             "shadow_hand and adroit_hand know theirs)")
        if args.wrist_joints is not None:
            options["wrist_joints"] = args.wrist_joints
        options["palm_body"] = args.palm_body
    elif getattr(args, "wrist_joints", None) is not None:
        raise ValueError(f"--wrist-joints is for your own hand file (with --palm-body); {args.model} knows its wrist")
    elif getattr(args, "palm_normal", None) is not None or getattr(args, "finger_axis", None) is not None:
        raise ValueError(f"--palm-normal and --finger-axis are for your own hand file (with --palm-body); {args.model} "
                         "knows its palm")
    if obj in HAND_OBJECTS:
        if args.object_body is not None:
            raise ValueError(f"--object-body names the body of an object file; --object {obj} is built in")
    elif getattr(args, "object_mass", None) is not None or getattr(args, "object_size", None) is not None:
        raise ValueError("--object-mass and --object-size apply to a built-in object (sphere, cylinder, box); an "
                         "object file brings its own")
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
    for option in ("--wrist", "--wrist-joints", "--object-body", "--object-in-palm", "--object-size", "--object-mass",
                   "--palm-normal", "--finger-axis"):
        if getattr(args, option[2:].replace("-", "_"), None) is not None:
            which = "your own hand file with --palm-body" if option == "--wrist-joints" else \
                "a third-party hand (shadow_hand, adroit_hand)"
            raise ValueError(f"{option} applies to {which}, not {model}")
    if model not in BUILTIN_MODELS and not str(model).startswith("package://") and not Path(model).is_file():
        from drake_grasp.hands import HAND_MODELS

        what = "is a directory, not a model file" if Path(model).is_dir() else "model file not found"
        raise FileNotFoundError(f"{what}: {model} (built-in models: {', '.join([*BUILTIN_MODELS, *HAND_MODELS])})")
    extra = getattr(args, "object_model", None)
    if extra is not None and not str(extra).startswith("package://") and not Path(extra).is_file():
        raise FileNotFoundError(f"--object-model file not found: {extra}")
    if extra is not None and model in BUILTIN_MODELS:
        raise ValueError(f"--object-model applies to a user model file, not the built-in {model} (it brings its "
                         "own object)")


def check_output_file(path: Path | None, option: str, suffixes=None) -> None:
    if path is None:
        return
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise ValueError(f"{option} {path}: expected a file ending in {' or '.join(suffixes)}")
    check_output_path(path, option)


def check_output_dir(path: Path, option: str) -> None:
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path} exists and is not a folder")
    parent = path.parent if str(path.parent) else Path(".")
    if not path.exists() and parent.exists() and not parent.is_dir():
        raise ValueError(f"{option} {path}: {parent} is a file, not a folder")
    if not path.exists() and not parent.is_dir():
        raise FileNotFoundError(f"{option} {path}: its parent folder {parent} does not exist")
    if not os.access(path if path.exists() else parent, os.W_OK):
        raise PermissionError(f"{option} {path}: not writable")


def _scene(args):
    from drake_grasp.scene import make_grasp_scene

    return make_grasp_scene(args.model, object_body=args.object, object_model=args.object_model, q0=args.q0)


@contextlib.contextmanager
def _quiet_drake(keep: bool, echo: bool):
    """Drake's parser warnings (hundreds for a MuJoCo hand: unsupported tags) silenced unless ``keep``;
    ``echo`` (--debug): each of Drake's lines printed too, not only the ParserWarning that sums them up."""
    import pydrake.common  # noqa: F401  (its logger hook first, so the level reaches C++ spdlog)

    from drake_grasp import parser_log

    logger = logging.getLogger("drake")
    level, echo_before = logger.level, parser_log.ECHO
    if not keep:
        logger.setLevel(logging.ERROR)
    parser_log.ECHO = echo
    try:
        yield
    finally:
        logger.setLevel(level)
        parser_log.ECHO = echo_before


def _closed_hand(args):
    """(scene, ClosedGrasp) of a third-party hand closed onto its object."""
    from drake_grasp.closing import close_hand
    from drake_grasp.scene import make_grasp_scene

    options = _hand_options(args)
    wrist = "" if "palm_body" in options and "wrist_joints" not in options else \
        f" (wrist {'fixed' if options['fix_wrist'] else 'free'})"
    progress(f"loading {args.model} with {options['object']}{wrist}")
    scene = make_grasp_scene(args.model, **options)
    progress(f"closing {args.model} onto {options['object']}")
    closed = close_hand(scene)
    progress(f"closed in {closed.time_s:.2f} s ({closed.iterations} iterations), {len(closed.contacts)} contacts")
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

    with _quiet_drake(args.debug, args.debug):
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


def cmd_analyze(args) -> int:
    _check_model(args)
    check_output_file(args.export, "--export", (".npz", ".mat"))
    check_output_file(args.export_subspaces, "--export-subspaces", (".npz", ".mat"))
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
    couplings = [f"{c.joint0} = {c.ratio:g} {c.joint1}" + (f" + {c.offset:g}" if c.offset else "") + f" ({c.source})"
                 for c in scene.couplings]
    if args.json:
        print(json.dumps(dict(result.to_dict(matrices=args.matrices), couplings=couplings), indent=2))
        return 0
    print(format_analysis(result))
    if couplings:
        print(f"  couplings: {'; '.join(couplings)}: H carries each coupled pair's actuated generalized force")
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
    for name in ("time_step", "contact_approximation"):
        if getattr(args, name, None) is not None:
            kwargs[name] = getattr(args, name)
    if "progress" in params:
        kwargs["progress"] = SimulationProgress(args.duration)
    if args.mu is not None:
        kwargs["controller"] = {"mu": args.mu}
    if getattr(args, "solve_skipping", False):
        kwargs.setdefault("controller", {})["solve_skipping"] = True
    if getattr(args, "min_normal_force", None) is not None:
        kwargs.setdefault("controller", {})["min_normal_force"] = args.min_normal_force
    if getattr(args, "regulation_mode", None) is not None:
        kwargs.setdefault("controller", {})["regulation_mode"] = args.regulation_mode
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
    from drake_grasp.hand_contacts import find_hand_contacts

    if "scene_options" not in inspect.signature(simulate).parameters:
        raise ValueError(f"simulate {args.model}: this version's drake_grasp.simulation.simulate() takes no "
                         "scene_options (third-party hands)")
    scene, closed, options = _closed_hand(args)
    context = scene.create_context()
    report = find_hand_contacts(scene.plant, context, scene.object_body)
    # The controller's rule: an actuator is idle when its row of the coupled H is zero at the grasp.
    cg = coupled_grasp(scene.plant, context, scene.object_body, couplings=scene.couplings, contacts=report.touching)
    kwargs.update(object_body=options.pop("object_body", None), q0=scene.q0, scene_options=options)
    wrist = ("fixed" if options["fix_wrist"] else "free") if scene.wrist_joints else "none"
    return {"object": closed.object, "wrist": wrist,
            "closing": closing_summary(closed), "contacts": contact_summary(report),
            "idle_actuators": list(cg.idle_actuators),
            "coupled_actuators": list(coupled_actuators(scene.plant, scene.couplings))}


def _check_simulate_options(args) -> None:
    """Options that would do nothing are errors; a push that starts after the run is a warning."""
    if args.disturbance is None:
        for option, given in (("--unknown-disturbance", args.unknown_disturbance),
                              ("--disturbance-start", args.disturbance_start is not None)):
            if given:
                raise ValueError(f"{option} needs --disturbance FX,FY,FZ (there is no push to apply)")
    elif args.disturbance_start is not None and args.disturbance_start >= args.duration:
        print(f"{PROG}: warning: --disturbance-start {args.disturbance_start:g} s is not before the end of the "
              f"run (--duration {args.duration:g} s): the push never happens", file=sys.stderr)
    if args.wait and not args.meshcat:
        raise ValueError("--wait needs --meshcat (there is no viewer to wait on)")


def cmd_simulate(args) -> int:
    try:
        from drake_grasp.simulation import simulate
    except ImportError as exc:
        raise ValueError(f"simulation is unavailable in this installation ({exc})") from exc
    _check_model(args)
    check_output_file(args.record, "--record", (".html",))
    _check_simulate_options(args)
    hand = _is_hand(args)
    kwargs = _simulate_kwargs(args, simulate)
    from drake_grasp.export import to_jsonable
    from drake_grasp.text import format_simulation
    from drake_grasp.verdict import simulation_extras, simulation_verdict

    meshcat = None
    if args.meshcat or args.record is not None:
        from pydrake.geometry import StartMeshcat

        progress("starting Meshcat")
        meshcat = StartMeshcat()
    disturbance = None
    if args.disturbance is not None:
        start = args.disturbance_start if args.disturbance_start is not None else min(0.5, args.duration / 4)
        disturbance = {"profile": "step", "force": args.disturbance, "start": start}
    with _quiet_drake(args.debug or not hand, args.debug):
        hand_section = _hand_for_simulation(args, simulate, kwargs) if hand else None
        pace = "" if hand else "; about real time"  # the Shadow hand's loop runs at about a quarter of it
        rate = 1.0 / max(1e-3, kwargs.get("time_step", 1e-3))
        progress(f"simulating {args.model} for {args.duration:g} s ({rate:g} Hz control{pace})")
        t0 = time.perf_counter()
        log = simulate(scene=args.model, duration=args.duration, disturbance=disturbance, meshcat=meshcat,
                       record=None if args.record is None else str(args.record),
                       known_disturbance=not args.unknown_disturbance, **kwargs)
        wall = time.perf_counter() - t0
    progress(f"simulated {args.duration:g} s in {wall:.1f} s wall")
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


_MODEL_OPTIONS = ("--object", "--object-model", "--object-body", "--palm-body", "--object-in-palm", "--object-size",
                  "--object-mass", "--palm-normal", "--finger-axis", "--wrist", "--wrist-joints", "--q0")


def _evaluation_grasp(args):
    """(grasp, w_ext, label) of evaluate's MODEL at its nominal grasp; (None, None, label) for the paper example."""
    if args.model is None:
        for option in _MODEL_OPTIONS:
            if getattr(args, option[2:].replace("-", "_"), None) is not None:
                raise ValueError(f"{option} applies to a MODEL (e.g. drake-grasp evaluate shadow_hand {option} ...); "
                                 "without one the paper example's numbers are perturbed")
        return None, None, "the paper example"
    if _is_hand(args):
        from drake_grasp.hand_analysis import hand_grasp

        with _quiet_drake(args.debug, args.debug):
            scene, _, _ = _closed_hand(args)
            grasp, w = hand_grasp(scene, mu=args.mu)
    else:
        scene = _scene(args)
        context = scene.create_context()
        grasp = scene.grasp(context, mu=args.mu)
        w = scene.object_weight(context)
    return grasp, w, f"{scene.model} / {scene.object_body.name()} ({grasp.num_contacts} contacts)"


def cmd_evaluate(args) -> int:
    from drake_grasp.export import to_jsonable
    from drake_grasp.perturbation import evaluate_perturbations

    if args.model is not None:
        _check_model(args)
    if args.out is None:  # Parquet when pyarrow is there (the scale extra), else the .npz the help promises
        args.out = Path("perturbations.parquet" if importlib.util.find_spec("pyarrow") else "perturbations.npz")
    elif args.out.suffix.lower() == ".parquet" and importlib.util.find_spec("pyarrow") is None:
        raise ValueError('--out: .parquet needs pyarrow (pip install "drake_grasp[scale]"); or give --out FILE.npz')
    check_output_file(args.out, "--out", (".parquet", ".npz"))
    check_output_file(args.figure, "--figure", (".png", ".pdf", ".svg"))
    if args.figure is not None:  # matplotlib's backend fails at the figure, after all the work: try it now
        try:
            import matplotlib.pyplot  # noqa: F401
        except Exception as exc:
            raise ValueError(f"--figure: matplotlib cannot start ({exc}; is MPLBACKEND set to a backend "
                             f"this machine has?)") from exc
    if args.scheduler is not None and args.backend != "dask":
        raise ValueError("--scheduler needs --backend dask")
    cores = os.cpu_count() or 1
    if args.backend == "process" and args.workers > cores:
        print(f"{PROG}: warning: --workers {args.workers} is more than this machine's {cores} cores: the extra "
              "workers only share them", file=sys.stderr)
    grasp, w_ext, label = _evaluation_grasp(args)
    client = None
    if args.backend == "dask" and args.scheduler is not None:
        if importlib.util.find_spec("distributed") is None:
            raise ValueError('the dask backend needs the scale extra: pip install "drake_grasp[scale]"')
        client = importlib.import_module("distributed").Client(args.scheduler, timeout="10s")
    where = f"{args.workers} worker(s), backend {args.backend}" if client is None else f"the cluster {args.scheduler}"
    progress(f"evaluating {args.num} perturbed grasps of {label} on {where}")
    try:
        summary = evaluate_perturbations(args.num, args.workers, args.backend, str(args.out),
                                         None if args.figure is None else str(args.figure), grasp=grasp,
                                         w_ext=w_ext, mu=args.mu if grasp is None else None, chunk_size=args.chunk_size,
                                         sigma_position=args.sigma_position, sigma_normal=args.sigma_normal,
                                         seed=args.seed, progress=not args.json, client=client)
    finally:
        if client is not None:
            client.close()
    if args.json:
        print(json.dumps(to_jsonable(summary), indent=2))
        return 0
    stats = summary["stats"]
    print(f"{args.num} perturbed grasps of {label} (sigma {args.sigma_position:g} m, "
          f"{args.sigma_normal:g} rad) -> {args.out}")
    print(f"  of the {stats['evaluated']} evaluated without error: in force closure {stats['closed_fraction']:.1%}; "
          f"Problem 6 feasible {stats['problem6_feasible_fraction']:.1%}")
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

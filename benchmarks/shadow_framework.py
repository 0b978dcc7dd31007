"""What a Python controller costs the Shadow hand's plant step, beside its own work (issue 12's real-time gap).

    python benchmarks/shadow_framework.py [--repeats 3] [--duration 2] [--work-us 500] [--out FILE]

``shadow.py``'s wall split leaves ~300 ms per simulated second in "plant and framework" beyond
the plant alone (~260 ms). This script separates the two suspects on the closed Shadow grasp
(SAP, 1 ms, the grasp's first command held), each run a fresh diagram, the three interleaved:

* ``const``: the plant fed by a ConstantVectorSource (no Python system): the floor;
* ``python_idle``: the same command from a Python LeafSystem with a 1 kHz periodic unrestricted
  update that reads the plant state and writes its discrete state (the controller's shape, no
  work): the systems framework's per-step cost of a Python update;
* ``python_busy``: the same system spinning ``--work-us`` µs of small dense solves per update
  (a stand-in for the controller's numpy and solver work): its ms per simulated second minus
  the work itself is what the plant and the framework then take. More than ``python_idle``
  means the plant's own step runs slower beside the work (its data evicted from the caches).

Writes ``benchmarks/shadow_framework_results.json`` (gitignored); wall ms per simulated second,
medians over ``--repeats``.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).with_name("shadow_framework_results.json")


def _dummy_controller(u, nx: int, work_us: float):
    from pydrake.systems.framework import EventStatus, LeafSystem

    class Dummy(LeafSystem):
        """A constant command written by a periodic unrestricted update (optionally after busy work)."""

        def __init__(self):
            super().__init__()
            self.u = np.array(u, dtype=float)
            self.state_port = self.DeclareVectorInputPort("plant_state", nx)
            self.index = self.DeclareDiscreteState(self.u)
            self.DeclareStateOutputPort("actuation", self.index)
            self.DeclarePeriodicUnrestrictedUpdateEvent(1e-3, 0.0, self._update)
            self.A = np.random.default_rng(0).normal(size=(60, 60))

        def _update(self, context, state):
            self.state_port.Eval(context)
            if work_us > 0:
                t = time.perf_counter()
                while time.perf_counter() - t < work_us * 1e-6:
                    np.linalg.solve(self.A, self.A[0])
            state.get_mutable_discrete_state(self.index).SetFromVector(self.u)
            return EventStatus.Succeeded()

    return Dummy()


def _run(kind: str, u0, duration: float, work_us: float) -> float:
    """Wall ms per simulated second of one fresh diagram."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_grasp.closing import close_hand
    from drake_grasp.hands import make_hand_scene

    scene = make_hand_scene("shadow_hand", object="sphere")
    close_hand(scene)
    builder, plant = scene.builder, scene.plant
    if kind == "const":
        src = builder.AddSystem(ConstantVectorSource(np.asarray(u0, dtype=float)))
        builder.Connect(src.get_output_port(), plant.get_actuation_input_port())
    else:
        ctrl = builder.AddSystem(_dummy_controller(u0, plant.num_positions() + plant.num_velocities(),
                                                   work_us if kind == "python_busy" else 0.0))
        builder.Connect(plant.get_state_output_port(), ctrl.get_input_port(0))
        builder.Connect(ctrl.get_output_port(0), plant.get_actuation_input_port())
    simulator = Simulator(scene.build())
    plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), scene.q0)
    simulator.Initialize()
    t = time.perf_counter()
    simulator.AdvanceTo(duration)
    return (time.perf_counter() - t) / duration * 1e3


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=2.0, help="simulated time per run [s]")
    ap.add_argument("--work-us", type=float, default=500.0, help="busy work per update [us]")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    logging.getLogger("drake").setLevel(logging.ERROR)
    from drake_grasp.simulation import simulate

    u0 = np.array(simulate("shadow_hand", duration=0.2).tau[-1])  # the held grasp's command
    runs = {"const": [], "python_idle": [], "python_busy": []}
    for _ in range(args.repeats):
        for kind in runs:
            runs[kind].append(_run(kind, u0, args.duration, args.work_us))
    med = {k: float(np.median(v)) for k, v in runs.items()}
    out = {
        "duration_s": args.duration, "repeats": args.repeats, "work_us": args.work_us,
        "ms_per_sim_s": med, "runs": runs,
        "python_update_us_per_step": med["python_idle"] - med["const"],  # 1000 steps a simulated second
        "plant_framework_beside_work_ms_per_sim_s": med["python_busy"] - args.work_us,
        "plant_slowdown_beside_work": (med["python_busy"] - args.work_us - med["python_idle"]) / med["const"],
    }
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()

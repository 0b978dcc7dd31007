"""Validation of the compliance model (issue 14) against the closed-loop SAP simulation.

    python benchmarks/compliance_validation.py                 # paper and three-finger hands, 5 s
    python benchmarks/compliance_validation.py --duration 15 --scenes paper_hand --out /tmp/v.json

For each built-in scene: ``simulate(scene)`` (SAP, 1 ms, the default controller) gives the
simulated contact forces ``x_sim`` and the applied actuation; a second, instrumented run of the
same diagram records the joint angles and the point pairs' slip speeds. The model is linearized
at the controller's nominal grasp (``make_grasp_scene(scene).grasp()``, the same contacts the
controller discovers) and fed the logged actuation and wrench:

* ``history``: :func:`drake_grasp.prediction.predict_contact_history` with SAP's parameters
  (``GraspCompliance.from_plant(..., tangential_ratio=0)``: normal Kelvin–Voigt element, the
  regularized stiction as a tangential damper), no fitted parameter;
* ``static_isotropic``: the static prediction with an isotropic elastic contact (it equals the
  controller's x_opt, NOTES §7);

and the relative error ``‖x_pred − x_sim‖ / ‖x_sim‖`` is split into the four subspaces
(each part's norm over ``‖x_sim‖``). Writes a JSON (default ``benchmarks/compliance_results.json``, not committed).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from drake_grasp.compliance import GraspCompliance
from drake_grasp.controller import WholeHandGraspController
from drake_grasp.prediction import predict_contact_forces, predict_contact_history
from drake_grasp.scene import make_grasp_scene
from drake_grasp.simulation import simulate
from drake_grasp.subspaces import decompose

REPORT_TIMES = (0.02, 0.05, 0.1, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 14.0)


class _SlipLogger(LeafSystem):
    """Slip speed [m/s] of each point pair touching the object, by hand body, every period."""

    def __init__(self, plant, object_index: int, period: float):
        super().__init__()
        self._obj = object_index
        self._port = self.DeclareAbstractInputPort("contact_results",
                                                   plant.get_contact_results_output_port().Allocate())
        self.rows: list[tuple[float, dict]] = []
        self.DeclarePeriodicPublishEvent(period_sec=period, offset_sec=0.0, publish=self._publish)

    def _publish(self, context):
        results = self._port.Eval(context)
        slips = {}
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            if self._obj in (a, b):
                hand = a if b == self._obj else b
                slips[hand] = max(slips.get(hand, 0.0), float(info.slip_speed()))
        self.rows.append((context.get_time(), slips))


def instrumented_run(scene: str, duration: float, period: float = 1e-3):
    """The simulate() diagram without disturbance, logging q and slip speeds (N rows)."""
    gs = make_grasp_scene(scene)
    builder, plant = gs.builder, gs.plant
    ctrl = builder.AddSystem(WholeHandGraspController(plant, gs.object_body, scene_graph=gs.scene_graph))
    builder.Connect(plant.get_state_output_port(), ctrl.get_plant_state_input_port())
    builder.Connect(ctrl.get_actuation_output_port(), plant.get_actuation_input_port())
    state_log = LogVectorOutput(plant.get_state_output_port(), builder, publish_period=period)
    slips = builder.AddSystem(_SlipLogger(plant, int(gs.object_body.index()), period))
    builder.Connect(plant.get_contact_results_output_port(), slips.get_input_port(0))
    diagram = gs.build()
    sim = Simulator(diagram)
    context = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), gs.q0)
    sim.Initialize()
    sim.AdvanceTo(duration)
    log = state_log.FindLog(context)
    body_of = [c.body_index for c in ctrl.contacts]
    slip = np.array([[row.get(b, 0.0) for b in body_of] for _, row in slips.rows])
    times = np.array([t for t, _ in slips.rows])
    return log.sample_times(), log.data().T[:, : plant.num_positions()], times, slip, gs


def _rel_parts(sub, x_pred, x_sim) -> dict:
    scale = float(np.linalg.norm(x_sim))
    e = sub.split(x_pred - x_sim)
    out = {p: float(np.linalg.norm(v) / scale) for p, v in e.items()}
    out["total"] = float(np.linalg.norm(x_pred - x_sim) / scale)
    return out


def validate(scene: str, duration: float) -> dict:
    t0 = time.perf_counter()
    log = simulate(scene, duration=duration)
    tq, q, ts, slip, gs = instrumented_run(scene, duration)
    ctx = gs.create_context()
    grasp = gs.grasp(ctx)
    sub = decompose(grasp)
    sap = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=0.0)
    iso = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=1.0)
    hist = predict_contact_history(grasp, log.times, log.tau, log.w_ext, sap)
    # Joint drift: the hand's generalized positions relative to t = 0 (revolute joints: q = angle).
    v_idx = [gs.plant.GetJointByName(name).position_start() for name in sap.velocity_names]
    rows = []
    for T in REPORT_TIMES:
        if T > duration + 1e-9:
            continue
        k = int(np.argmin(np.abs(log.times - T)))
        kq = int(np.argmin(np.abs(tq - T)))
        ks = int(np.argmin(np.abs(ts - T)))
        x_sim = log.x_sim[k]
        static = predict_contact_forces(grasp, log.tau[k], log.w_ext[k], iso)
        rows.append(dict(
            time=float(log.times[k]),
            force_norm_sim=float(np.linalg.norm(x_sim)),
            PI_norm_sim=float(np.linalg.norm(sub.split(x_sim)["PI"])),
            PI_norm_history=float(np.linalg.norm(sub.split(hist.x[k])["PI"])),
            PI_norm_static_isotropic=float(np.linalg.norm(static.parts["PI"])),
            error_history=_rel_parts(sub, hist.x[k], x_sim),
            error_static_isotropic=_rel_parts(sub, static.x, x_sim),
            error_x_opt=_rel_parts(sub, log.x_opt[k], x_sim),
            joint_drift_sim_mrad=(1e3 * (q[kq, v_idx] - q[0, v_idx])).tolist(),
            joint_drift_history_mrad=(1e3 * hist.delta_q[k]).tolist(),
            slip_speed_sim_mm_s=(1e3 * slip[ks]).tolist(),
            slip_speed_history_mm_s=(1e3 * hist.slip_velocity[k]).tolist(),
            cone_ratio_sim=log.cone_ratio[k].tolist(),
            normal_sim=x_sim.reshape(-1, 3)[:, 2].tolist(),
            normal_history=hist.x[k].reshape(-1, 3)[:, 2].tolist(),
        ))
    return dict(
        scene=scene, duration_s=duration, contact_names=list(grasp.contact_names),
        joint_names=list(sap.velocity_names),
        sap_parameters=dict(k_normal=sap.k_normal.tolist(), c_normal=sap.c_normal.tolist(),
                            c_tangential=sap.c_tangential.tolist(), delassus=sap.info.get("delassus"),
                            near_rigid=sap.info.get("near_rigid"), sigma=sap.info.get("sigma"),
                            time_step=sap.info.get("time_step")),
        rows=rows, wall_time_s=time.perf_counter() - t0,
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["paper_hand", "three_finger_hand"])
    parser.add_argument("--duration", type=float, default=5.0)
    default_out = Path(__file__).resolve().parent / "compliance_results.json"
    parser.add_argument("--out", default=str(default_out))
    args = parser.parse_args(argv)
    results = [validate(s, args.duration) for s in args.scenes]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1))
    for r in results:
        print(r["scene"])
        for row in r["rows"]:
            e = row["error_history"]
            print(f"  t={row['time']:5.2f}  hist err {e['total']:.3f} (PI {e['PI']:.3f} AI {e['AI']:.3f})  "
                  f"x_opt err {row['error_x_opt']['total']:.3f}  PI sim {row['PI_norm_sim']:.2f} "
                  f"pred {row['PI_norm_history']:.2f}  max slip sim {max(row['slip_speed_sim_mm_s']):.4f} "
                  f"pred {max(row['slip_speed_history_mm_s']):.4f} mm/s  max |dq| sim "
                  f"{max(map(abs, row['joint_drift_sim_mrad'])):.2f} pred "
                  f"{max(map(abs, row['joint_drift_history_mrad'])):.2f} mrad")


if __name__ == "__main__":
    main()

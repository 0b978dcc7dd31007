"""Validation of the compliance model (issue 14) against the closed-loop SAP simulation.

    python benchmarks/compliance_validation.py                 # paper and three-finger hands, 5 s
    python benchmarks/compliance_validation.py --duration 15 --scenes paper_hand --out /tmp/v.json
    python benchmarks/compliance_validation.py --scenes shadow_hand --duration 2   # needs the hands extra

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
* ``history_sap``: the same history with SAP's contact law (``contact_law="sap"``: each step's
  forces the cone projection of their trial forces, one convex solve), the hand's and object's
  inertia and joint damping (``dynamics=True``) and the penetration the scene starts with as the
  preload (``λ0_n = k_n · depth``, :func:`drake_grasp.sap_contact.contact_penetrations`; zero on
  the built-in hands, whose contacts start at tangency).

The Shadow hand (``shadow_hand``, the hands extra): closed on its sphere by
:func:`drake_grasp.closing.close_hand` (a kinematic closing that leaves the hand 0.2–0.5 mm
inside the sphere), simulated from that ``q0`` with its J0–J1 couplings; the model is the coupled
one (``GraspCompliance.from_plant(..., couplings=scene.couplings)``) on the controller's nominal
grasp, whose coupled H is checked against :func:`drake_grasp.couplings.coupled_grasp`.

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
from drake_grasp.sap_contact import contact_penetrations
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


def closed_q0(scene: str):
    """``q0`` for :func:`simulate` and :func:`make_grasp_scene`: None for the built-in scenes, the
    :func:`~drake_grasp.closing.close_hand` grasp for a third-party hand (as ``simulate`` closes it)."""
    if scene in ("paper_hand", "three_finger_hand"):
        return None
    from drake_grasp.closing import close_hand  # the hands extra

    gs = make_grasp_scene(scene)
    close_hand(gs)
    return np.array(gs.q0)


def instrumented_run(scene: str, duration: float, period: float = 1e-3, *, q0=None, controller=None):
    """The simulate() diagram without disturbance, logging q and slip speeds (N rows)."""
    gs = make_grasp_scene(scene, q0=q0)
    builder, plant = gs.builder, gs.plant
    kwargs = dict(controller or {}, scene_graph=gs.scene_graph, grasp_positions=gs.q0)
    if getattr(gs, "couplings", None):
        kwargs["couplings"] = gs.couplings
    ctrl = builder.AddSystem(WholeHandGraspController(plant, gs.object_body, **kwargs))
    builder.Connect(plant.get_state_output_port(), ctrl.get_plant_state_input_port())
    builder.Connect(ctrl.get_actuation_output_port(), plant.get_actuation_input_port())
    builder.Connect(gs.scene_graph.get_query_output_port(), ctrl.get_geometry_query_input_port())  # as simulate()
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
    return log.sample_times(), log.data().T[:, : plant.num_positions()], times, slip, gs, ctrl


def _rel_parts(sub, x_pred, x_sim) -> dict:
    scale = float(np.linalg.norm(x_sim))
    e = sub.split(x_pred - x_sim)
    out = {p: float(np.linalg.norm(v) / scale) for p, v in e.items()}
    out["total"] = float(np.linalg.norm(x_pred - x_sim) / scale)
    return out


def model_grasp(gs, ctx, ctrl=None):
    """The grasp the model is linearized at: the scene's nominal grasp (built-in hands), or the
    controller's coupled nominal grasp, checked against :func:`coupled_grasp` (third-party hands)."""
    couplings = tuple(getattr(gs, "couplings", None) or ())
    if not couplings:
        return gs.grasp(ctx), couplings
    from drake_grasp.couplings import coupled_grasp

    cg = coupled_grasp(gs.plant, ctx, gs.object_body, couplings=couplings).grasp
    if ctrl is not None:
        assert cg.contact_names == ctrl.nominal_grasp.contact_names
        assert np.abs(cg.H - ctrl.nominal_grasp.H).max() <= 1e-9 * max(1.0, np.abs(cg.H).max())
    return cg, couplings


def sap_preload(gs, ctx, grasp, compliance) -> np.ndarray:
    """``λ0`` (3n,): the normal spring force of the penetration the scene starts with."""
    lam0 = np.zeros(grasp.num_forces)
    lam0[2::3] = compliance.k_normal * contact_penetrations(gs.plant, ctx, gs.object_body, grasp.contacts)
    return lam0


ABLATION = {  # which ingredient of history_sap does what (--ablation)
    "active_set+dynamics+preload": dict(dynamics=True, preload=True, contact_law="active_set"),
    "sap_law": dict(dynamics=False, preload=False, contact_law="sap"),
    "sap_law+preload": dict(dynamics=False, preload=True, contact_law="sap"),
    "sap_law+dynamics": dict(dynamics=True, preload=False, contact_law="sap"),
}


def validate(scene: str, duration: float, controller=None, ablation: bool = False) -> dict:
    t0 = time.perf_counter()
    q0 = closed_q0(scene)
    log = simulate(scene, duration=duration, q0=q0, controller=controller)
    tq, q, ts, slip, gs, ctrl = instrumented_run(scene, duration, q0=q0, controller=controller)
    ctx = gs.create_context()
    grasp, couplings = model_grasp(gs, ctx, ctrl)
    assert tuple(grasp.contact_names) == tuple(log.contact_names)
    sub = decompose(grasp)
    sap = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=0.0, couplings=couplings)
    iso = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=1.0, couplings=couplings)
    hist = predict_contact_history(grasp, log.times, log.tau, log.w_ext, sap)
    lam0 = sap_preload(gs, ctx, grasp, sap)
    t1 = time.perf_counter()
    hist_sap = predict_contact_history(grasp, log.times, log.tau, log.w_ext, sap, preload=lam0, dynamics=True,
                                       contact_law="sap")
    sap_law_time = time.perf_counter() - t1
    # Joint drift: the hand's generalized positions relative to t = 0 (revolute joints: q = angle),
    # on the model's coordinates (the independent ones with couplings).
    v_idx = [gs.plant.GetJointByName(name).position_start() for name in sap.velocity_names]
    variants = {}
    if ablation:
        for label, opt in ABLATION.items():
            variants[label] = predict_contact_history(grasp, log.times, log.tau, log.w_ext, sap,
                                                      preload=lam0 if opt["preload"] else None,
                                                      dynamics=opt["dynamics"], contact_law=opt["contact_law"]).x
        k_static = sap.with_stiffness(k_tangential=0.3 * sap.k_normal)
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
            error_history_sap=_rel_parts(sub, hist_sap.x[k], x_sim),
            PI_norm_history_sap=float(np.linalg.norm(sub.split(hist_sap.x[k])["PI"])),
            released_history=int(hist.released[k].sum()), sliding_history=int(hist.sliding[k].sum()),
            released_history_sap=int(hist_sap.released[k].sum()), sliding_history_sap=int(hist_sap.sliding[k].sum()),
            normal_history_sap=hist_sap.x[k].reshape(-1, 3)[:, 2].tolist(),
            joint_drift_history_sap_mrad=(1e3 * hist_sap.delta_q[k]).tolist(),
            slip_speed_history_sap_mm_s=(1e3 * hist_sap.slip_velocity[k]).tolist(),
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
        if ablation:
            rows[-1]["error_ablation"] = {label: _rel_parts(sub, xv[k], x_sim) for label, xv in variants.items()}
            rows[-1]["error_ablation"]["static_kt0.3+preload"] = _rel_parts(
                sub, predict_contact_forces(grasp, log.tau[k], log.w_ext[k], k_static, preload=lam0).x, x_sim)
    return dict(
        scene=scene, duration_s=duration, contact_names=list(grasp.contact_names),
        joint_names=list(sap.velocity_names),
        sap_parameters=dict(k_normal=sap.k_normal.tolist(), c_normal=sap.c_normal.tolist(),
                            c_tangential=sap.c_tangential.tolist(), delassus=sap.info.get("delassus"),
                            near_rigid=sap.info.get("near_rigid"), sigma=sap.info.get("sigma"),
                            time_step=sap.info.get("time_step")),
        couplings=[(c.joint0, c.joint1, c.ratio) for c in couplings],
        preload_normal=lam0[2::3].tolist(), PI_norm_preload=float(np.linalg.norm(sub.split(lam0)["PI"])),
        dims=dict(sub.dims), sap_law_wall_time_s=sap_law_time,
        rows=rows, wall_time_s=time.perf_counter() - t0,
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["paper_hand", "three_finger_hand"],
                        choices=["paper_hand", "three_finger_hand", "shadow_hand"])
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--ablation", action="store_true",
                        help="also the history_sap variants without one of its ingredients (slower)")
    parser.add_argument("--no-regulation", action="store_true",
                        help="pure force control (regulation_bandwidth=None), as the tests run it")
    default_out = Path(__file__).resolve().parent / "compliance_results.json"
    parser.add_argument("--out", default=str(default_out))
    args = parser.parse_args(argv)
    controller = {"regulation_bandwidth": None} if args.no_regulation else None
    results = [validate(s, args.duration, controller, args.ablation) for s in args.scenes]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1))
    for r in results:
        print(r["scene"])
        for row in r["rows"]:
            e = row["error_history"]
            es = row["error_history_sap"]
            print(f"  t={row['time']:5.2f}  hist err {e['total']:.3f} (PI {e['PI']:.3f} AI {e['AI']:.3f})  "
                  f"sap-law err {es['total']:.3f} (PI {es['PI']:.3f} AI {es['AI']:.3f})  "
                  f"x_opt err {row['error_x_opt']['total']:.3f}  PI sim {row['PI_norm_sim']:.2f} "
                  f"pred {row['PI_norm_history']:.2f}  max slip sim {max(row['slip_speed_sim_mm_s']):.4f} "
                  f"pred {max(row['slip_speed_history_mm_s']):.4f} mm/s  max |dq| sim "
                  f"{max(map(abs, row['joint_drift_sim_mrad'])):.2f} pred "
                  f"{max(map(abs, row['joint_drift_history_mrad'])):.2f} / sap-law "
                  f"{max(map(abs, row['joint_drift_history_sap_mrad'])):.2f} mrad, slip sap-law "
                  f"{max(row['slip_speed_history_sap_mm_s']):.4f} mm/s")
            if "error_ablation" in row:
                print("    ablation: " + "  ".join(f"{k} {v['total']:.3f}" for k, v in row["error_ablation"].items()))


if __name__ == "__main__":
    main()

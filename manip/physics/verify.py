"""`manip verify`: the paper's inverse-dynamics equations (eqns 10-17), and the rigid payload's regressor
(objects with shape, issue 31), against mj_inverse."""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from . import twolink as P
from .payloads import draw_shapes, rigid_params_of
from .plant import Plant

TOLERANCE = 1e-9  # largest accepted relative error of a verified term
RIGID_TOLERANCE = 1e-12  # the same for the rigid payload's regressor (issue 31's target)
PSI_KEYS = ("psi11", "psi12", "psi21", "psi22", "psi31", "psi32")
PSI_EQNS = {"psi11": 12, "psi21": 13, "psi31": 14, "psi12": 15, "psi22": 16, "psi32": 17}
CHUNK = 100  # batch members per compiled model (compile time grows faster than linearly)


def random_states(rng, n, ndof):
    """Random joint positions [m or rad], velocities and accelerations, each (n, ndof)."""
    return (rng.uniform(-np.pi, np.pi, (n, ndof)), rng.uniform(-5, 5, (n, ndof)), rng.uniform(-20, 20, (n, ndof)))


def random_payloads(rng, n):
    """Random (M [kg] in [0.1, 10], B [N s/m] in [0, 10], K [N/m] in [0, 10]), shape (n, 3)."""
    return np.column_stack([rng.uniform(0.1, 10, n), rng.uniform(0, 10, n), rng.uniform(0, 10, n)])


def rigid_chunk(arm: Plant, rng, n: int):
    """(mj_inverse's payload torque, Psi_rigid . theta), each (n, 2) [N m], at n random states of the
    arm ``arm`` (n members) with random payloads and random shapes in the training ranges (draw_shapes):
    the torque with the payload minus the bare arm's, qacc set directly, the payload actuator's force
    taken out by Plant.inverse_dynamics."""
    geo = P.arm_params(arm.model)
    q, qd, qdd = random_states(rng, n, 2)
    p = random_payloads(rng, n)
    p6 = np.column_stack([p, draw_shapes(rng, p[:, 0])])
    arm.set_payloads(p6)
    with_payload = arm.inverse_dynamics(q, qd, qdd)
    arm.remove_payloads()
    bare = arm.inverse_dynamics(q, qd, qdd)
    return with_payload - bare, P.rigid_payload_torque(P.psi_rigid(q, qd, qdd, geo.l1, geo.l2), rigid_params_of(p6))


def _errors(got, ref):
    """(max absolute error, max relative error) over states; relative = |got-ref| / |ref| per state."""
    diff = np.linalg.norm(np.atleast_2d(got - ref), axis=-1)
    return float(diff.max()), float((diff / np.linalg.norm(np.atleast_2d(ref), axis=-1)).max())


def run(n_states: int = 1000, seed: int = 0) -> dict:
    """Compare analytic dynamics with MuJoCo at ``n_states`` random states and payloads.

    (a) cart: M x'' + B x' + K x against mj_inverse;
    (b) arm: motor torque with payload minus without it, against M Psi_1 + B Psi_2 + K Psi_3;
    (c) arm: eqn 10, J^T (M x'' + B x' + K x) + tau_idm with the analytic tau_idm, against mj_inverse;
    (d) arm with an object with shape (rigid_chunk; its own random stream, so (a)-(c) draw as before);
    plus each printed Psi equation's largest absolute difference from the verified form.
    """
    if not isinstance(n_states, int) or n_states < 1:
        raise InputError(f"--states {n_states!r}: expected an integer >= 1")
    rng = np.random.default_rng(seed)
    res = {k: [] for k in ("cart_ref", "cart_got", "pay_ref", "pay_got", "full_ref", "full_got", "idm_ref", "idm_got")}
    printed = {k: 0.0 for k in PSI_KEYS}
    sizes = [min(CHUNK, n_states - i) for i in range(0, n_states, CHUNK)]
    carts, arms = {}, {}
    for n in sizes:
        cart = carts.setdefault(n, Plant("cart", n))
        arm = arms.setdefault(n, Plant("arm", n))
        geo = P.arm_params(arm.model)
        # (a) cart
        x, v, a = random_states(rng, n, 1)
        p = random_payloads(rng, n)
        cart.set_payloads(p)
        res["cart_got"].append(p[:, :1] * a + p[:, 1:2] * v + p[:, 2:] * x)
        res["cart_ref"].append(cart.inverse_dynamics(x, v, a))
        # (b), (c) arm
        q, qd, qdd = random_states(rng, n, 2)
        p = random_payloads(rng, n)
        arm.set_payloads(p)
        with_payload = arm.inverse_dynamics(q, qd, qdd)
        arm.remove_payloads()
        bare = arm.inverse_dynamics(q, qd, qdd)
        psi = P.psi(q, qd, qdd, geo.l1, geo.l2)
        res["pay_ref"].append(with_payload - bare)
        res["pay_got"].append(P.payload_torque(psi, *p.T))
        idm = P.arm_inverse_dynamics(q, qd, qdd, geo)
        res["idm_ref"].append(bare)
        res["idm_got"].append(idm)
        res["full_ref"].append(with_payload)
        res["full_got"].append(P.payload_torque_cartesian(q, qd, qdd, *p.T, geo.l1, geo.l2) + idm)
        diff = np.abs(P.psi_printed(q, qd, qdd, geo.l1, geo.l2) - psi).max(axis=0)
        for k in PSI_KEYS:
            j, i = int(k[3]) - 1, int(k[4]) - 1
            printed[k] = max(printed[k], float(diff[j, i]))
    rigid_rng = np.random.default_rng([seed, 31])  # its own stream: the checks above draw as before
    for ref, got in (rigid_chunk(arms[n], rigid_rng, n) for n in sizes):
        res.setdefault("rigid_ref", []).append(ref)
        res.setdefault("rigid_got", []).append(got)
    cat = {k: np.concatenate(v) for k, v in res.items()}
    out = {"n_states": n_states, "seed": seed, "tolerance": TOLERANCE, "rigid_tolerance": RIGID_TOLERANCE}
    for key, name in (("cart", "cart"), ("arm_payload", "pay"), ("arm_full", "full"), ("arm_idm", "idm"),
                      ("arm_rigid", "rigid")):
        out[f"{key}_max_abs_err"], out[f"{key}_max_rel_err"] = _errors(cat[f"{name}_got"], cat[f"{name}_ref"])
    out["printed_max_abs_diff"] = printed
    out["ok"] = all(out[f"{k}_max_rel_err"] <= TOLERANCE for k in ("cart", "arm_payload", "arm_full", "arm_idm")) \
        and out["arm_rigid_max_rel_err"] <= RIGID_TOLERANCE
    return out


def format_table(r: dict) -> str:
    """The human-readable report of ``run``."""
    rows = [
        ("(a) cart: M x''+B x'+K x  vs mj_inverse", "cart"),
        ("(b) arm: payload torque  vs M Psi1+B Psi2+K Psi3", "arm_payload"),
        ("(c) arm: eqn 10 J^T(..)+tau_idm  vs mj_inverse", "arm_full"),
        ("    arm: analytic tau_idm  vs mj_inverse (bare arm)", "arm_idm"),
        ("(d) arm, shaped object: torque vs Psi_rigid . theta", "arm_rigid"),
    ]
    lines = [f"manip verify: {r['n_states']} random states and payloads, seed {r['seed']}, "
             f"tolerance {r['tolerance']:g} relative", "",
             f"{'check':52s} {'max abs err':>12s} {'max rel err':>12s}  result"]
    for label, k in rows:
        ok = r[f"{k}_max_rel_err"] <= (r["rigid_tolerance"] if k == "arm_rigid" else r["tolerance"])
        lines.append(f"{label:52s} {r[f'{k}_max_abs_err']:12.3e} {r[f'{k}_max_rel_err']:12.3e}  "
                     f"{'ok' if ok else 'FAIL'}")
    lines += [f"(d): random shapes in the training ranges, theta = (M, M cx, M cy, I, B, K); tolerance "
              f"{r['rigid_tolerance']:g} relative"]
    lines += ["", "Psi as printed in the paper vs the verified form (max abs difference over the same states):"]
    for k in PSI_KEYS:
        d = r["printed_max_abs_diff"][k]
        verdict = "matches" if d <= 1e-9 else "WRONG as printed (see ERRATA.md)"
        lines.append(f"  {k} (eqn {PSI_EQNS[k]})  {d:12.3e}  {verdict}")
    return "\n".join(lines)

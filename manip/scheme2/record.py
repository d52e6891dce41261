"""What a scheme-2 run records: learning metrics, the last seconds of learning, and the test
holds (each entered by a switch; manip.estimators.recognition measures them), checkpointed."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..estimators import bound, recognition
from ..learned_psi import segment_fit
from ..physics import sensors
from ..physics.payloads import Payload, class_set, in_shape_range
from ..physics.retina import UNKNOWN_CUE
from ..runs import folders
from ..runs.loop import ArrayRecorder
from .config import EstimationConfig
from .loop import LOG_HEAD, Scheme2

FIT_STEPS = 2000  # samples of the trajectory learned Psi is measured on (psi_fit) [2 ms]


def test_schedule(cfg: EstimationConfig) -> np.ndarray:
    """Object index of every hold of a test pass, the warm-up hold first (manip.estimators.recognition)."""
    groups = [o.cue for o in cfg.test_objects] if cfg.classes else None  # Section 7: the class changes at every switch
    return recognition.hold_sequence(len(cfg.test_objects), cfg.test_holds, cfg.seed, groups)


def shown_cue(cfg: EstimationConfig, obj: Payload) -> int:
    """The cue a test hold of ``obj`` shows (cfg.cue_shown): its own, the next class's (cyclically,
    in the order of cfg.classes), or the cue no class uses."""
    if cfg.cue_shown == "unknown":
        return UNKNOWN_CUE
    if cfg.cue_shown == "next":
        cues = [c for _, _, c in class_set(cfg.classes)]
        return cues[(cues.index(obj.cue) + 1) % len(cues)]
    return obj.cue


def n_test_epochs(cfg: EstimationConfig) -> int:
    """Two passes over the holds: with the estimate's feedforward, then with feedback alone."""
    return 2 * len(test_schedule(cfg))


class Recorder2(ArrayRecorder):
    """Learning metrics, the last seconds of learning, and the test holds (checkpointed)."""

    def __init__(self, cfg: EstimationConfig, n: int, T: int, T_hold: int, n_learn: int):
        P, nd = len(cfg.reported), cfg.ndof
        self.cfg, self.T, self.T_hold, self.n_learn = cfg, T, T_hold, n_learn
        spec = sensors.parse(cfg.sensor_noise, cfg.model)
        self.sigma = 0.0 if spec.exact else spec.q_error_std  # the q error std the bound assumes [rad or m]
        self.seq = test_schedule(cfg)
        H = len(self.seq) - 1
        self.per_window = max(1, int(round(cfg.metric_every / cfg.epoch)))
        W = -(-n_learn // self.per_window)
        self.n_trace = min(n_learn, max(1, int(round(cfg.trace_seconds / cfg.epoch))))
        C = 3 * nd + len(cfg.params)
        dt = cfg.test_hold / T_hold
        self.late = late_probe(cfg)  # the 1 s probe, for holds longer than 1 s
        G = recognition.error_curve(np.zeros((T_hold, 1)), dt).shape[0]
        self.a = {
            "window_end_s": np.full(W, np.nan), "ufb_ms": np.full((W, n), np.nan),
            "est_rel_err": np.full((W, n, P), np.nan), "acc_ufb": np.zeros(n), "acc_err": np.zeros((n, P)),
            "acc_n": np.zeros(1),
            "learn_trace": np.full((self.n_trace * T, C), np.nan),
            "learn_desired": np.full((self.n_trace * T, nd, 3), np.nan),
            "learn_true": np.full((self.n_trace, 6 if cfg.rigid else 3), np.nan),
            "hold_err": np.full((n, H, len(recognition.PROBES) + 1, P), np.nan), "hold_rec": np.full((n, H), np.nan),
            "hold_curve": np.full((n, H, G, P), np.nan), "hold_est": np.full((n, H, P), np.nan),
            # under noisy sensing, the Cramer-Rao bound std of each parameter at each probe (manip.estimators.bound)
            "hold_bound": np.full((n, H, len(probe_times(cfg, T_hold)), P), np.nan),
            **({"hold_err_late": np.full((n, H, P), np.nan)} if self.late else {}),
            # segment_fit: the output-error fit's error 0.5 s after the switch, and the samples it fitted
            **({"hold_err_fit": np.full((n, H, P), np.nan), "hold_fit_samples": np.zeros((n, H), dtype=np.int64)}
               if cfg.fits_segment else {}),
            "hold_sq_learned": np.full((n, H), np.nan), "hold_sq_fb": np.full((n, H), np.nan),
            "test_trace": np.full((H + 1, T_hold, C), np.nan), "test_desired": np.full((H + 1, T_hold, nd, 3), np.nan),
            "test_fb_trace": np.full((H + 1, T_hold, C), np.nan),  # the feedback-only pass (side-by-side video)
            # structured Psi: the calibration hold's normal equations for the experts' units, the units they set
            "cal_A": np.zeros((n, P, P)), "cal_b": np.zeros((n, P)), "cal_scale": np.full((n, P), np.nan),
            # learned Psi: analytic and learned along psi_fit's trajectory, seed 0 (psi_fit.npz, the report's figure)
            **({"fit_analytic": np.full((FIT_STEPS, P, nd), np.nan), "fit_learned": np.full((FIT_STEPS, P, nd), np.nan)}
               if cfg.psi != "analytic" else {}),
        }

    def learning_epoch(self, e: int, sim: Scheme2, payloads: np.ndarray, xd: np.ndarray) -> None:
        a, cfg, T = self.a, self.cfg, self.T
        half = sim.p_hat()[:, T // 2:].mean(axis=1)  # (N, P): mean estimate over the epoch's second half
        a["acc_ufb"] += (sim.trace[:, :, cfg.ndof:2 * cfg.ndof] ** 2).mean(axis=(1, 2))
        a["acc_err"] += reported_error(cfg, half[:, None], payloads)[:, 0]
        a["acc_n"] += 1
        if (e + 1) % self.per_window == 0 or e + 1 == self.n_learn:
            w = e // self.per_window
            a["window_end_s"][w] = (e + 1) * cfg.epoch
            a["ufb_ms"][w], a["est_rel_err"][w] = a["acc_ufb"] / a["acc_n"], a["acc_err"] / a["acc_n"]
            for k in ("acc_ufb", "acc_err", "acc_n"):
                a[k][...] = 0
        te = e - (self.n_learn - self.n_trace)
        if te >= 0:
            span = slice(te * T, (te + 1) * T)
            a["learn_trace"][span], a["learn_desired"][span], a["learn_true"][te] = sim.trace[0], xd[0], payloads[0]

    def test_hold(self, h: int, fb_only: bool, sim: Scheme2, payloads: np.ndarray, xd: np.ndarray) -> None:
        """Hold h of a test pass (0: the warm-up, not measured)."""
        a = self.a
        if fb_only:
            a["test_fb_trace"][h] = sim.trace[0]
        else:
            a["test_trace"][h], a["test_desired"][h] = sim.trace[0], xd[0]
        if h == 0:
            return
        i = h - 1
        if fb_only:
            a["hold_sq_fb"][:, i] = sim.tracking_sq_error(xd)
            return
        dt = self.cfg.test_hold / self.T_hold
        rel = reported_error(self.cfg, sim.p_hat(), payloads)  # (N, T, P)
        a["hold_err"][:, i] = rel[:, recognition.probe_indices(self.T_hold, dt)]
        if self.late:
            a["hold_err_late"][:, i] = rel[:, int(round(recognition.LATE_PROBE / dt))]
        tol = recognition.RIGID_TOLERANCE if self.cfg.rigid else recognition.TOLERANCE
        a["hold_rec"][:, i] = recognition.recognition_time(rel, dt, tol)
        a["hold_curve"][:, i] = recognition.error_curve(rel, dt)
        mean = sim.p_hat()[:, self.T_hold // 2:].mean(axis=1)
        a["hold_est"][:, i] = recognition.rigid_reported(mean) if self.cfg.rigid else mean
        a["hold_sq_learned"][:, i] = sim.tracking_sq_error(xd)
        if self.sigma > 0:
            a["hold_bound"][:, i] = self.hold_bound(sim, payloads)
        if self.cfg.fits_segment:
            probe = int(round(segment_fit.PROBE / dt))
            p0 = sim.p_hat()[:, probe]  # the network's estimate there
            seg = segment_fit.segment_before(sim.log, sim.age, LOG_HEAD + probe, sim.consts.sensing.delay)
            fitted = segment_fit.fit(kin=sim.kin, body=sim.consts.body, dt=sim.dt, p0=p0, seg=seg)
            a["hold_err_fit"][:, i] = reported_error(self.cfg, fitted[:, None], payloads)[:, 0]
            a["hold_fit_samples"][:, i] = seg.n

    def hold_bound(self, sim: Scheme2, payloads: np.ndarray) -> np.ndarray:
        """(N, probe times, P): the bound std of each reported parameter (relative; cx, cy in metres)
        at each probe time (probe_times), from the measured q of the hold just run, conditioned on
        the commands it issued and unknown switch state (manip.estimators.bound)."""
        nd = self.cfg.ndof
        u = sim.trace[:, :, :nd] + sim.trace[:, :, nd:2 * nd]  # u_ff + u_fb: the command applied at each step
        q0, qd0 = sim.epoch_start
        cfg = self.cfg
        times = probe_times(cfg, self.T_hold)
        out = np.full((sim.n, len(times), len(cfg.reported)), np.nan)
        ok = (sim.status[:, 0] == 1) & np.isfinite(u).all(axis=(1, 2))  # a diverged seed's hold has no bound
        if ok.any():
            kw = {"payloads": payloads[ok], "q0": q0[ok], "qd0": qd0[ok], "u": u[ok], "sigma": self.sigma,
                  "probes": times}
            if cfg.rigid:  # its columns in the order of cfg.reported
                out[ok] = bound.hold_bounds_rigid(**kw)[..., [bound.RIGID_REPORT.index(p) for p in cfg.reported]]
            else:
                out[ok] = bound.hold_bounds(model=cfg.model, estimate=cfg.est_index, **kw)
        return out

    def save(self, out: Path, traces: bool = True) -> None:
        """metrics.npz (when there was learning), recognition.npz, and with ``traces`` the trace files."""
        a, cfg = self.a, self.cfg
        if self.n_learn:
            folders.write_npz(out / "metrics.npz", **{k: a[k] for k in ("window_end_s", "ufb_ms", "est_rel_err")},
                           estimate=np.array(list(cfg.reported)))
        true = np.array([reported_true(cfg, o) for o in cfg.test_objects])
        keys = ("hold_err", "hold_rec", "hold_curve", "hold_bound", *(("hold_err_late",) if self.late else ()),
                *(("hold_err_fit", "hold_fit_samples") if cfg.fits_segment else ()))
        folders.write_npz(out / "recognition.npz", **{k: a[k] for k in keys},
                       hold_object=self.seq[1:], probes=np.array(recognition.PROBES), curve_dt=recognition.CURVE_DT,
                       true=true, estimate=np.array(list(cfg.reported)),
                       in_range=np.array([in_range(o, cfg.ranges()) for o in cfg.test_objects]))
        if not traces:
            return
        if self.n_learn:
            folders.write_npz(out / "trace_learn.npz", trace=a["learn_trace"], desired=a["learn_desired"],
                           true=a["learn_true"], dt=np.array(cfg.epoch / self.T))
        folders.write_npz(out / "trace_test.npz", trace=a["test_trace"], desired=a["test_desired"],
                       trace_fb=a["test_fb_trace"], dt=np.array(cfg.test_hold / self.T_hold),
                       true=np.array([trace_true(cfg, o) for o in cfg.test_objects]), hold_object=self.seq)
        if "fit_learned" in a:
            folders.write_npz(out / "psi_fit.npz", analytic=a["fit_analytic"], learned=a["fit_learned"],
                              dt=np.array(cfg.test_hold / self.T_hold), estimate=np.array(list(cfg.estimate)))


def in_range(o: Payload, ranges: np.ndarray) -> bool:
    """M, B, K within the training ranges (3, 2), and the shape within its ranges."""
    return bool(all(lo <= v <= hi for v, (lo, hi) in zip(o.params, ranges))) and in_shape_range(o)


def late_probe(cfg: EstimationConfig) -> bool:
    """The test holds are long enough for the 1 s probe (recognition.LATE_PROBE)."""
    return cfg.test_hold > recognition.LATE_PROBE


def probe_times(cfg: EstimationConfig, T_hold: int) -> tuple[float, ...]:
    """Every probe time of a test hold [s]: recognition.PROBES, the 1 s probe when the hold is
    longer, and the hold's last sample."""
    dt = cfg.test_hold / T_hold
    return (*recognition.PROBES, *((recognition.LATE_PROBE,) if late_probe(cfg) else ()), (T_hold - 1) * dt)


def probe_labels(cfg: EstimationConfig) -> list[str]:
    """The keys of error_vs_time and bound_vs_time, in probe_times' order."""
    return [f"{t:g}" for t in recognition.PROBES] + (["1"] if late_probe(cfg) else []) + ["end"]


def reported_true(cfg: EstimationConfig, o: Payload) -> tuple[float, ...]:
    """An object's true values of what is reported of it (cfg.reported): M, B, K, or for a rigid
    payload M, B, K, I, cx, cy."""
    return (o.M, o.B, o.K, o.I, o.cx, o.cy) if cfg.rigid else o.params


def trace_true(cfg: EstimationConfig, o: Payload) -> tuple[float, ...]:
    """An object's true values of the parameters the trace's estimates are of: M, B, K, or for a
    rigid payload its six linear parameters."""
    return o.rigid_params if cfg.rigid else o.params


def reported_error(cfg: EstimationConfig, est: np.ndarray, payloads: np.ndarray) -> np.ndarray:
    """The errors (N, T, P) of estimates est (N, T, P) of payloads (N, 3; rigid (N, 6) of
    cfg.payload_row): relative of each estimated parameter, or a rigid payload's M, B, K, I
    relative and cx, cy in metres (recognition.rigid_error)."""
    if cfg.rigid:
        return recognition.rigid_error(est, recognition.rigid_reported(cfg.true_params(payloads)))
    return recognition.relative_error(est, payloads[:, cfg.est_index])

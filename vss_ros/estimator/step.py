"""One sample of the filter (record, update, predict, re-run on a detection) and the
compiled loop over a whole recording."""
from __future__ import annotations

from numba import njit
import numpy as np

from vss_ros.estimator.dynamics import drive
from vss_ros.estimator.glr import GLR_SPACING, mix_output
from vss_ros.estimator.layout import Cfg, Mem, N_STATES, R_P, R_REP, R_U, R_UL, R_X, R_Z, State
from vss_ros.estimator.predict import ekf_predict
from vss_ros.estimator.repeats import last_repeats, repeated_wall, repeats
from vss_ros.estimator.rerun import (
    reach,
    relinearise,
    rerun,
    rerun_between,
    rerun_changed,
    restore,
)
from vss_ros.estimator.restart import place_wall
from vss_ros.estimator.update import ekf_update
from vss_ros.model import P_LEVER
from vss_ros.update_law import N_UL


@njit(cache=True)
def ekf_step(x, P, z, u_cmd, ul, cfg, phys, qc, mem, buf, rec, y_out, s_out, x_post, P_post):
    """One sample: record it, correct with ``z`` (NaN: missing), write the posterior to
    ``x_post``/``P_post``, predict to the next sample.

    When this step found a contact in the data, the filter goes back to the recorded
    sample before the contact began (the estimate's r first beyond the found wall) and runs
    the recorded samples again with the wall in the model: without it, the samples between
    the contact and its (SVF-delayed) detection were explained without a wall, and the
    filter started the wall from a state that had absorbed it (on the ideal rig Kw ran away).
    When it detected a softer (or vanished) wall (``watch_change``) or a gone wall's
    return (``_watch_return``), the filter goes back to the sample the change most likely
    came at and re-runs the samples since with the wall learnt afresh
    (``rerun_changed``). The posteriors already given out stay as they were. ``u_cmd``: the
    setpoints in effect over the coming interval (the drives' lag is applied here).
    """
    nr = rec.shape[0]
    n = x.shape[0]
    h = int(mem[Mem.REC_HEAD])
    for i in range(4):
        rec[h, R_Z + i] = z[i]
    u = rec[h, R_U:R_U + 4]         # the drives' setpoints and lag, recorded for a re-run
    drive(u_cmd, cfg, mem, u)
    for i in range(N_UL):
        rec[h, R_UL + i] = ul[i]
    for i in range(n):
        rec[h, R_X + i] = x[i]
        for j in range(n):
            rec[h, R_P + i * n + j] = P[i, j]
    mem[Mem.REC_HEAD] = (h + 1) % nr
    mem[Mem.REC_FILL] = min(mem[Mem.REC_FILL] + 1.0, nr)
    mem[Mem.SAMPLES] += 1.0
    m = repeats(rec, h, cfg, mem)
    rec[h, R_REP] = m
    ekf_update(x, P, z, cfg, phys, mem, y_out, s_out)
    x_post[:] = x
    P_post[:, :] = P
    if m > 0.0:
        repeated_wall(P_post, m)
    mix_output(x_post, P_post, cfg, mem)
    ekf_predict(x, P, u, ul, cfg, phys, qc, mem, buf)
    rewind = mem[Mem.REWIND]
    if rewind == 0.0 and mem[Mem.PASS] != 1.0:
        return
    mem[Mem.REWIND] = 0.0
    fill = reach(mem, buf)
    nis, nnis = mem[Mem.NIS_SUM], mem[Mem.NIS_N]
    if rewind == 0.0:             # a slow contact's second pass
        relinearise(x, P, rec, h, cfg, phys, qc, mem, buf)
    elif rewind < 0.0 and mem[Mem.GLR_BACK] > 0.0:     # a jump in Kw, Dw (glr.py)
        back = int(mem[Mem.GLR_BACK])
        mem[Mem.GLR_BACK] = 0.0
        span = int(round(GLR_SPACING / cfg[Cfg.TS]))
        top = min(back + span, int(mem[Mem.REC_FILL]) - 1)
        if mem[Mem.RELEARNT] == 0.0 and mem[Mem.CONTACT_FROM_PRIOR] == 1.0:
            # the wall the contact fit placed, on states that held the place's prior before
            # it was found: never from those (Kw learnt afresh with the place that wide
            # stays at its prior's width, each waiting for the other)
            top = min(top, max(int(mem[Mem.SAMPLES] - mem[Mem.CONTACT_FOUND_AT]) - 1, 1))
        rerun_between(x, P, rec, h, top, max(min(back - span, top), 0), cfg, phys, qc, mem,
                      buf)
    elif rewind < 0.0:            # a gone wall back: from where it most likely came
        rerun_changed(x, P, rec, h, min(int(-rewind), fill - 1), cfg, phys, qc, mem, buf)
    else:                         # a contact: back to the estimate's r first beyond it
        xw, pxw = x[State.WALL_REST], P[State.WALL_REST, State.WALL_REST]
        L = phys[P_LEVER]
        back = 0                  # samples back from this one (0: this one)
        while back < fill - 1:
            if rec[(h - back) % nr, R_X + State.R] * L <= xw:
                break
            back += 1
        restore(x, P, rec, (h - back) % nr)
        std = cfg[Cfg.WALL_REST_STD]
        mem[Mem.CONTACT_FOUND_AT] = mem[Mem.SAMPLES]
        wide = std > 0.0 and P[State.WALL_REST, State.WALL_REST] >= 0.25 * std * std
        mem[Mem.CONTACT_FROM_PRIOR] = 1.0 if wide else 0.0
        place_wall(x, P, mem, xw, pxw, mem[Mem.HINGE_KW], mem[Mem.HINGE_DW], cfg)
        mem[Mem.CONTACT_SAMPLE] = mem[Mem.SAMPLES] - 1.0 - back
        mem[Mem.CONTACT_PLACE_VAR] = pxw
        mem[Mem.CONTACT_PLACE_FREE] = mem[Mem.PLACE_FREE]
        mem[Mem.PASS] = 0.0
        rerun(x, P, rec, h, back, -1, cfg, phys, qc, mem, buf)
    mem[Mem.NIS_SUM], mem[Mem.NIS_N] = nis, nnis      # the window's innovations count once


@njit(cache=True)
def run_batch(x, P, Z, U, UL, cfg, phys, qc, mem, buf, rec, y, s):
    """Run the filter over a whole recording from (x, P), in place (``x``, ``P``, ``mem``,
    ``buf``, ``rec`` carry on; ``y``, ``s`` hold the last innovations). ``Z`` (n, 4)
    measurements at t(k) (NaN rows: sample missing, predict only), ``U`` (n, 2) commands in
    effect from t(k) to t(k+1), ``UL`` (n, N_UL) update-law inputs. Returns the posterior
    states (n, N_STATES), their variances (n, N_STATES), the innovations and their variances
    (n, 5), the Kw/Dw covariance (n,), the contact flags (n,), the walls learnt afresh so
    far (n,) and the earlier periods each sample's readings repeat bit for bit (n,)."""
    n = Z.shape[0]
    X = np.empty((n, N_STATES))
    Pd = np.empty((n, N_STATES))
    Y = np.empty((n, 5))
    S = np.empty((n, 5))
    Cw = np.empty(n)
    contact = np.empty(n)
    starts = np.empty(n)
    rep = np.empty(n)
    xp = np.empty(N_STATES)
    Pp = np.empty((N_STATES, N_STATES))
    for kk in range(n):
        contact[kk] = mem[Mem.CONTACT]
        ekf_step(x, P, Z[kk], U[kk], UL[kk], cfg, phys, qc, mem, buf, rec, y, s, xp, Pp)
        X[kk] = xp
        for i in range(N_STATES):
            Pd[kk, i] = Pp[i, i]
        Cw[kk] = Pp[State.KW, State.DW]
        Y[kk] = y
        S[kk] = s
        starts[kk] = mem[Mem.STARTS]
        rep[kk] = last_repeats(mem, rec)
    return X, Pd, Y, S, Cw, contact, starts, rep

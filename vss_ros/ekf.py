"""Transitional re-exports of vss_ros.estimator under the old names."""
from vss_ros.estimator.layout import *  # noqa
from vss_ros.estimator.layout import Cfg, Mem, State
from vss_ros.estimator.config import QUANT_CAP_RATE as QUANT_CAP_RATE  # noqa
from vss_ros.estimator.config import REPEAT_SEARCH as REPEAT_SEARCH  # noqa
from vss_ros.estimator.config import ConfigError as ConfigError  # noqa
from vss_ros.estimator.config import EstimatorConfig as EstimatorConfig  # noqa
from vss_ros.estimator.config import kernel_config as kernel_config  # noqa
from vss_ros.estimator.config import torque_noise_in_use as torque_noise_in_use  # noqa
from vss_ros.estimator.config import new_memory as new_aux  # noqa
from vss_ros.estimator.config import new_history as new_history  # noqa
from vss_ros.estimator.config import new_record as new_record  # noqa
from vss_ros.estimator.config import process_noise as process_noise  # noqa
from vss_ros.estimator.config import initial_state as initial_state  # noqa
from vss_ros.estimator.kalman import scalar_update as _scalar_update  # noqa
from vss_ros.estimator.kalman import pair_update as _pair_update  # noqa
from vss_ros.estimator.kalman import project_state as _project_state  # noqa
from vss_ros.estimator.kalman import scale_state as _scale_state  # noqa
from vss_ros.estimator.dynamics import SUBSTEP_DAMPING as SUBSTEP_DAMPING  # noqa
from vss_ros.estimator.dynamics import MAX_SUBSTEPS as MAX_SUBSTEPS  # noqa
from vss_ros.estimator.dynamics import _wall_force_est as _wall_force_est  # noqa
from vss_ros.estimator.dynamics import wall_contact as wall_contact  # noqa
from vss_ros.estimator.dynamics import spring_accel as _spring_accel  # noqa
from vss_ros.estimator.dynamics import wall_accel as _wall_accel  # noqa
from vss_ros.estimator.dynamics import bilinear_force_var as _bilinear_force_var  # noqa
from vss_ros.estimator.dynamics import wall_force_hat as _wall_force_hat  # noqa
from vss_ros.estimator.dynamics import project as _project  # noqa
from vss_ros.estimator.dynamics import drive as _drive  # noqa
from vss_ros.estimator.update import PLACE_HOLD_Z as PLACE_HOLD_Z  # noqa
from vss_ros.estimator.update import _q1_cell as _q1_cell  # noqa
from vss_ros.estimator.update import ekf_update as ekf_update  # noqa
from vss_ros.estimator.noise import TN_NIS_CLIP as TN_NIS_CLIP  # noqa
from vss_ros.estimator.noise import TN_MAX as TN_MAX  # noqa
from vss_ros.estimator.noise import learn_torque_noise as _learn_torque_noise  # noqa
from vss_ros.estimator.hinge import _hinge_sse as _hinge_sse  # noqa
from vss_ros.estimator.hinge import _free_torque as _free_torque  # noqa
from vss_ros.estimator.hinge import _hinge_scan as _hinge_scan  # noqa
from vss_ros.estimator.hinge import _newest_torque as _newest_torque  # noqa
from vss_ros.estimator.hinge import hinge_fit as _hinge_fit  # noqa
from vss_ros.estimator.contact import DETECT_WINDOW as DETECT_WINDOW  # noqa
from vss_ros.estimator.contact import DETECT_SAMPLES as DETECT_SAMPLES  # noqa
from vss_ros.estimator.contact import learn_free_noise as _learn_free_noise  # noqa
from vss_ros.estimator.contact import _frozen_torque as _frozen_torque  # noqa
from vss_ros.estimator.contact import steps_crossed as _steps_crossed  # noqa
from vss_ros.estimator.contact import _beyond_frozen as _beyond_frozen  # noqa
from vss_ros.estimator.contact import contact_level as _contact_level  # noqa
from vss_ros.estimator.contact import free_ms as _free_ms  # noqa
from vss_ros.estimator.contact import watch_contact as _watch_contact  # noqa
from vss_ros.estimator.restart import FRESH_RATE_STD as FRESH_RATE_STD  # noqa
from vss_ros.estimator.restart import restart_wall as _restart_wall  # noqa
from vss_ros.estimator.restart import restart_output as _restart_output  # noqa
from vss_ros.estimator.restart import place_wall as _place_wall  # noqa
from vss_ros.estimator.change import CHANGE_HOLD as CHANGE_HOLD  # noqa
from vss_ros.estimator.change import CHANGE_WINDOW as CHANGE_WINDOW  # noqa
from vss_ros.estimator.change import CHANGE_Z_MEAN as CHANGE_Z_MEAN  # noqa
from vss_ros.estimator.change import CHANGE_Z_WIDEN as CHANGE_Z_WIDEN  # noqa
from vss_ros.estimator.change import CHANGE_WIDEN_MIN as CHANGE_WIDEN_MIN  # noqa
from vss_ros.estimator.change import QUIET_BEFORE as QUIET_BEFORE  # noqa
from vss_ros.estimator.change import watch_change as _watch_change  # noqa
from vss_ros.estimator.change import reset_mean as _reset_mean  # noqa
from vss_ros.estimator.change import _hold_implied_kw as _hold_implied_kw  # noqa
from vss_ros.estimator.change import _widening as _widening  # noqa
from vss_ros.estimator.change import _mean_residual_z as _mean_residual_z  # noqa
from vss_ros.estimator.change import request_change_rerun as _request_change_rerun  # noqa
from vss_ros.estimator.change import count_change as _count_change  # noqa
from vss_ros.estimator.fading import FADE_CHANGE as FADE_CHANGE  # noqa
from vss_ros.estimator.fading import FADE_MAX as FADE_MAX  # noqa
from vss_ros.estimator.fading import FADE_GATE as FADE_GATE  # noqa
from vss_ros.estimator.fading import FADE_GAP as FADE_GAP  # noqa
from vss_ros.estimator.fading import _fade_wall as _fade_wall  # noqa
from vss_ros.estimator.fading import fade as _fade  # noqa
from vss_ros.estimator.absence import watch_absence as _watch_absence  # noqa
from vss_ros.estimator.absence import _watch_return as _watch_return  # noqa
from vss_ros.estimator.predict import XW_WALK_TIME as XW_WALK_TIME  # noqa
from vss_ros.estimator.predict import ekf_predict as ekf_predict  # noqa
from vss_ros.estimator.repeats import REPEAT_WINDOW as REPEAT_WINDOW  # noqa
from vss_ros.estimator.repeats import _same_readings as _same_readings  # noqa
from vss_ros.estimator.repeats import repeats as _repeats  # noqa
from vss_ros.estimator.repeats import repeated_wall as _repeated_wall  # noqa
from vss_ros.estimator.repeats import last_repeats as _last_repeats  # noqa
from vss_ros.estimator.rerun import CHANGE_CANDIDATES as CHANGE_CANDIDATES  # noqa
from vss_ros.estimator.rerun import RELIN_AFTER as RELIN_AFTER  # noqa
from vss_ros.estimator.rerun import RELIN_SPAN as RELIN_SPAN  # noqa
from vss_ros.estimator.rerun import restore as _restore  # noqa
from vss_ros.estimator.rerun import rerun as _rerun  # noqa
from vss_ros.estimator.rerun import reach as _reach  # noqa
from vss_ros.estimator.rerun import rerun_changed as _rerun_changed  # noqa
from vss_ros.estimator.rerun import relinearise as _relinearise  # noqa
from vss_ros.estimator.step import ekf_step as ekf_step  # noqa
from vss_ros.estimator.step import run_batch as run_batch  # noqa
from vss_ros.estimator.streaming import Estimator as Estimator  # noqa
from vss_ros.estimator.kalman import FREEZE_PLACE, FREEZE_WALL  # noqa
IR = State.R
IRD = State.R_DOT
IQ1 = State.Q1
IQ2 = State.Q2
IK = State.KVSA
IKW = State.KW
IDW = State.DW
IXW = State.WALL_REST
IQE = State.Q1_ERROR
C_TS = Cfg.TS
C_NSUB = Cfg.SUBSTEPS
C_BELT = Cfg.BELT
C_ALPHA_K = Cfg.ALPHA_K
C_ALPHA_D = Cfg.ALPHA_D
C_RSTEP = Cfg.R_STEP
C_Q1STEP = Cfg.Q1_STEP
C_Q2STEP = Cfg.Q2_STEP
C_QUANT = Cfg.QUANT_AWARE
C_QUANT_MAX = Cfg.QUANT_MAX
C_R_RDOT = Cfg.R_DOT_NOISE
C_USE_KVSA = Cfg.USE_KVSA
C_TAU = Cfg.SCHEDULE_TAU
C_ALPHA_BOOST = Cfg.ALPHA_BOOST
C_Q_BOOST = Cfg.Q_BOOST
C_KVSA_FLOOR = Cfg.KVSA_FLOOR
C_IV = Cfg.INSTRUMENT
C_PLAY = Cfg.PLAY
C_FRICTION = Cfg.FRICTION
C_RB = Cfg.BELT_DAMPING
C_LIMIT = Cfg.SPRING_LIMIT
C_KSTOP = Cfg.STOP_STIFFNESS
C_EXPONENT = Cfg.EXPONENT
C_XW_STD = Cfg.WALL_REST_STD
C_DET_K = Cfg.CONTACT_K
C_DET_MIN = Cfg.CONTACT_MIN
C_RELEARN = Cfg.RELEARN_AFTER
C_KW0_STD = Cfg.KW0_STD
C_DW0_STD = Cfg.DW0_STD
C_XW_PRIOR = Cfg.WALL_REST
C_UNILATERAL = Cfg.UNILATERAL
C_SVF_DELAY = Cfg.SVF_DELAY
C_CHG_Z = Cfg.CHANGE_Z
C_CHG_T = Cfg.CHANGE_TIME
C_CHG_WARM = Cfg.CHANGE_WARMUP
C_CHG_FLOOR = Cfg.CHANGE_FLOOR
C_KW0 = Cfg.KW0
C_DW0 = Cfg.DW0
C_FADE_NIS = Cfg.FADE_NIS
C_FADE_T = Cfg.FADE_TIME
C_DRIVE_DECAY = Cfg.DRIVE_DECAY
C_DRIVE_TAU = Cfg.DRIVE_TAU
C_TN_LEARN = Cfg.TN_LEARN_TIME
C_REP_EVERY = Cfg.REPEAT_EVERY
A_TC = Mem.T_CONTACT
A_NIS = Mem.NIS_SUM
A_NNIS = Mem.NIS_N
A_CONTACT = Mem.CONTACT
A_FOUND = Mem.FOUND
A_MS = Mem.FREE_MS
A_NFREE = Mem.FREE_N
A_ABOVE = Mem.ABOVE
A_OUT = Mem.T_OUT
A_HEAD = Mem.HIST_HEAD
A_NBUF = Mem.HIST_FILL
A_CONTACTS = Mem.STARTS
A_EVAR = Mem.RESID_VAR
A_NE = Mem.RESID_N
A_RUN = Mem.RUN
A_CHANGES = Mem.CHANGES
A_REWIND = Mem.REWIND
A_HHEAD = Mem.REC_HEAD
A_HFILL = Mem.REC_FILL
A_FNIS = Mem.FADE_NIS
A_ABSENT = Mem.ABSENT
A_FADED = Mem.FADED
A_SEEN = Mem.SEEN
A_HKW = Mem.HINGE_KW
A_HDW = Mem.HINGE_DW
A_V1 = Mem.V1
A_V2 = Mem.V2
A_VSET = Mem.V_SET
A_NNEG = Mem.NEG_N
A_MSN = Mem.NEG_MS
A_Q1CELL = Mem.Q1_CELL
A_XWFREE = Mem.PLACE_FREE
A_FADEN = Mem.FADE_N
A_RELEARNT = Mem.RELEARNT
A_LTN = Mem.LOG_TN
A_CW = Mem.MEAN_W
A_CM = Mem.MEAN_RESID
A_CQ = Mem.MEAN_VAR
A_CT = Mem.MEAN_TORQUE
A_CRUN = Mem.MEAN_RUN
A_DMAX = Mem.DEPTH_MAX
A_NSAMP = Mem.SAMPLES
A_CSAMP = Mem.CONTACT_SAMPLE
A_PASS = Mem.PASS
A_PXW = Mem.CONTACT_PLACE_VAR
A_KINKLESS = Mem.CONTACT_PLACE_FREE
A_WIDE = Mem.WIDE_N
A_QUIET = Mem.QUIET
A_QBEFORE = Mem.QUIET_BEFORE
A_PERIOD = Mem.PERIOD
A_PSEARCH = Mem.PERIOD_SEARCH
N_AUX = N_MEM  # noqa

"""The kernels' array layouts: the state ``x``, the configuration ``cfg`` and the memory
``mem`` the compiled kernels share, each slot named once with its unit and meaning.

The kernels are numba functions over flat float arrays (a record type would compile to the
same code but cannot be resized live); ``IntEnum`` members index them by name and compile
to the same constants as plain integers. Adding a state, a setting or a memory slot is one
line here and the code that uses it.
"""
from __future__ import annotations

from enum import IntEnum

from vss_ros.update_law import N_UL


class State(IntEnum):
    """The filter's state ``x`` (docs/model.md, the estimator's state)."""

    R = 0               # [rad] output angle
    R_DOT = 1           # [rad/s] output rate
    Q1 = 2              # [m] pivot position
    Q2 = 3              # [rad] motor-2 equilibrium angle
    KVSA = 4            # [Nm/rad] actuator stiffness at the output
    KW = 5              # [N/m] wall stiffness
    DW = 6              # [N s/m] wall damping
    WALL_REST = 7       # [m] wall rest position xw0
    Q1_ERROR = 8        # [m] pivot encoder's persistent error (considered, never estimated)


N_STATES = len(State)
STATE_NAMES = tuple(s.name.lower() for s in State)
WALL_STATES = (State.KW, State.DW, State.WALL_REST)


class Cfg(IntEnum):
    """The kernels' configuration vector ``cfg`` (packed by ``config.kernel_config``)."""

    TS = 0                  # [s] sample time
    SUBSTEPS = 1            # output-dynamics sub-steps per sample (least)
    BELT = 2                # 1: belt anticipation (Kvsa_eff), 0: Kvsa
    ALPHA_K = 3             # update-law gain for Kw [1/(Nm s^2)]
    ALPHA_D = 4             # update-law gain for Dw [1/Nm]
    R_STEP = 5              # [rad] output encoder step
    Q1_STEP = 6             # [m] pivot encoder step
    Q2_STEP = 7             # [rad] motor-2 encoder step
    QUANT_AWARE = 8         # 1: output reading variance inflated by its error's persistence
    QUANT_MAX = 9           # that inflation's cap [samples at the rig's rate]
    R_DOT_NOISE = 10        # [rad/s] std of the SVF r_dot reading; inf: unused
    USE_KVSA = 11           # 1: Kvsa(q1, q2, r) read as a measurement
    SCHEDULE_TAU = 12       # [s] in contact over which the boosts decay
    ALPHA_BOOST = 13        # update-law gain multiplier at a (re)start
    Q_BOOST = 14            # Kw, Dw process-noise multiplier at a (re)start
    KVSA_FLOOR = 15         # relative floor of the Kvsa reading's std
    INSTRUMENT = 16         # 1: update law regressed on the q2 rates (instruments)
    PLAY = 17               # [rad] backlash width
    FRICTION = 18           # [Nm] output dry friction
    BELT_DAMPING = 19       # [Nms/rad] damping parallel to the belt
    SPRING_LIMIT = 20       # [rad] spring deflection beyond which it bottoms out; inf: never
    STOP_STIFFNESS = 21     # [Nm/rad] bottomed-out spring stiffness
    EXPONENT = 22           # Hunt-Crossley exponent (1: Kelvin-Voigt)
    WALL_REST_STD = 23      # [m] width of the wall place's prior; 0: the rig file's is exact
    CONTACT_K = 24          # contact: wall torque beyond this many free-motion RMS ...
    CONTACT_MIN = 25        # ... and beyond this [Nm]
    RELEARN_AFTER = 26      # [s] away from (or not seeing) a wall before it may be new (gone)
    KW0_STD = 27            # [N/m] Kw's prior std
    DW0_STD = 28            # [N s/m] Dw's prior std
    WALL_REST = 29          # [m] the rig file's wall place (the prior's mean)
    UNILATERAL = 30         # 1: the wall force is clipped at zero (a string only pulls)
    SVF_DELAY = 31          # [s] the SVF's group delay
    CHANGE_Z = 32           # change: the torque residual beyond this many RMS ...
    CHANGE_TIME = 33        # ... on one side this long [s]; 0: never
    CHANGE_WARMUP = 34      # [s] in contact after a (re)start before the RMS is learnt
    CHANGE_FLOOR = 35       # the residual's RMS at least this share of the wall torque
    KW0 = 36                # [N/m] Kw's prior mean
    DW0 = 37                # [N s/m] Dw's prior mean
    FADE_NIS = 38           # fading: output innovations' moving NIS above this ...
    FADE_TIME = 39          # ... over this time constant [s]; 0: never
    DRIVE_DECAY = 40        # the drives' velocity error's decay over one sample
    DRIVE_TAU = 41          # [s] the drives' first-order lag
    TN_LEARN_TIME = 42      # [s] over which the torque noise is learnt upward; 0: never
    REPEAT_EVERY = 43       # samples between searches for repeating readings


N_CFG = len(Cfg)


class Mem(IntEnum):
    """The kernels' memory ``mem`` (counters, flags, running means), carried from sample to
    sample and copied for a re-run (``new_memory``)."""

    T_CONTACT = 0           # [s] time in contact since the wall was (re)started
    NIS_SUM = 1             # sum of the output, q1, q2 readings' NIS
    NIS_N = 2               # ... and their count
    CONTACT = 3             # 1: the last prediction was in contact
    FOUND = 4               # 1: a wall is in the model (found in the data or given)
    FREE_MS = 5             # [Nm^2] free-motion mean square of the wall torque
    FREE_N = 6              # free-motion samples behind it
    ABOVE = 7               # samples in a row above the contact threshold
    T_OUT = 8               # [s] out of contact
    HIST_HEAD = 9           # the contact detector's ring: slot written next
    HIST_FILL = 10          # ... samples in it
    STARTS = 11             # walls learnt afresh so far (contacts found, changes)
    RESID_VAR = 12          # [Nm^2] the change test's residual variance
    RESID_N = 13            # ... samples behind it
    RUN = 14                # signed run length of the residual beyond its bound
    CHANGES = 15            # wall changes detected so far
    REWIND = 16             # > 0: a contact found this step; < 0: a change, samples to re-run
    REC_HEAD = 17           # the sample record's ring: slot written next
    REC_FILL = 18           # ... samples in it
    FADE_NIS = 19           # the output innovations' moving NIS (fading)
    ABSENT = 20             # [s] in contact with no wall seen; < 0: gone, out of the model
    FADED = 21              # log variance factor of this fading episode; < 0: counted, then
                            # minus the quiet time [s] before the next may count
    SEEN = 22               # samples in a row a gone wall's torque was seen
    HINGE_KW = 23           # [N/m] the contact detector's hinge fit's Kw
    HINGE_DW = 24           # [N s/m] ... and Dw
    V1 = 25                 # [m/s] motor 1's velocity (the drives' lag)
    V2 = 26                 # [rad/s] motor 2's velocity
    V_SET = 27              # 1: the drives' velocities are set
    NEG_N = 28              # negative free-motion wall torque samples
    NEG_MS = 29             # [Nm^2] ... their mean square
    Q1_CELL = 30            # [m] the pivot position q1_error belongs to (NaN: none yet)
    PLACE_FREE = 31         # 1: the wall place is the prior's (learnt from the first sample)
    FADE_N = 32             # samples since this fading episode began
    RELEARNT = 33           # 1: the wall is one learnt afresh from kw0, dw0
    LOG_TN = 34             # log of the torque noise's variance factor (learnt)
    MEAN_W = 35             # the change test's averages over CHANGE_WINDOW: the samples'
                            # independent shares ...
    MEAN_RESID = 36         # ... the residual [Nm] so weighted
    MEAN_TORQUE = 37        # ... the wall torque [Nm] so weighted
    MEAN_VAR = 38           # ... the estimate's share of its variance [Nm^2]
    MEAN_RUN = 39           # samples in a row that average was beyond its bound
    DEPTH_MAX = 40          # [m] deepest into this wall since it was learnt afresh
    SAMPLES = 41            # samples stepped
    CONTACT_SAMPLE = 42     # the sample the last found contact's re-run began at
    PASS = 43               # that contact's second pass: -1 none, 0 waiting, 1 due
    CONTACT_PLACE_VAR = 44  # [m^2] the place's variance at that contact
    CONTACT_PLACE_FREE = 45  # its PLACE_FREE at that contact
    WIDE_N = 46             # samples in a row the average was beyond CHANGE_Z_WIDEN sd
    QUIET = 47              # [s] in contact it was within it before
    QUIET_BEFORE = 48       # ... that quiet time when the excursion began
    PERIOD = 49             # [samples] the readings repeat exactly with (0: none found)
    PERIOD_SEARCH = 50      # samples since that period was last searched for


N_MEM = len(Mem)

# the sample record (``new_record``), one row a sample: z (4), u (4: setpoints, velocity
# errors), ul (update-law inputs), the earlier periods its readings repeat, prior x, prior P
R_Z, R_U, R_UL = 0, 4, 8
R_REP = R_UL + N_UL
R_X = R_REP + 1
R_P = R_X + N_STATES
N_REC = R_P + N_STATES * N_STATES

Z95 = 1.959963984540054  # two-sided 95 % quantile of the normal distribution

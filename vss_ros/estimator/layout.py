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
    CHANGE_Z = 32           # the torque residual within this many RMS is noise (absence)
    CHANGE_WARMUP = 33      # [s] in contact after a (re)start before the RMS is learnt
    CHANGE_FLOOR = 34       # the residual's RMS at least this share of the wall torque
    KW0 = 35                # [N/m] Kw's prior mean
    DW0 = 36                # [N s/m] Dw's prior mean
    DRIVE_DECAY = 37        # the drives' velocity error's decay over one sample
    DRIVE_TAU = 38          # [s] the drives' first-order lag
    TN_LEARN_TIME = 39      # [s] over which the torque noise is learnt upward; 0: never
    REPEAT_EVERY = 40       # samples between searches for repeating readings
    CHANGE_RATE = 41        # [1/s] prior rate of wall changes in contact (glr.py); 0: never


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
    CHANGES = 14            # wall changes detected so far
    REWIND = 15             # > 0: a contact found this step; < 0: a change, samples to re-run
    REC_HEAD = 16           # the sample record's ring: slot written next
    REC_FILL = 17           # ... samples in it
    ABSENT = 18             # [s] in contact with no wall seen; < 0: gone, out of the model
    SEEN = 19               # samples in a row a gone wall's torque was seen
    HINGE_KW = 20           # [N/m] the contact detector's hinge fit's Kw
    HINGE_DW = 21           # [N s/m] ... and Dw
    V1 = 22                 # [m/s] motor 1's velocity (the drives' lag)
    V2 = 23                 # [rad/s] motor 2's velocity
    V_SET = 24              # 1: the drives' velocities are set
    NEG_N = 25              # negative free-motion wall torque samples
    NEG_MS = 26             # [Nm^2] ... their mean square
    Q1_CELL = 27            # [m] the pivot position q1_error belongs to (NaN: none yet)
    PLACE_FREE = 28         # 1: the wall place is the prior's (learnt from the first sample)
    RELEARNT = 29           # 1: the wall is one learnt afresh from kw0, dw0
    LOG_TN = 30             # log of the torque noise's variance factor (learnt)
    DEPTH_MAX = 31          # [m] deepest into this wall since it was learnt afresh
    SAMPLES = 32            # samples stepped
    CONTACT_SAMPLE = 33     # the sample the last found contact's re-run began at
    PASS = 34               # that contact's second pass: -1 none, 0 waiting, 1 due
    CONTACT_PLACE_VAR = 35  # [m^2] the place's variance at that contact
    CONTACT_PLACE_FREE = 36  # its PLACE_FREE at that contact
    PERIOD = 37             # [samples] the readings repeat exactly with (0: none found)
    PERIOD_SEARCH = 38      # samples since that period was last searched for
    GLR_CLOCK = 39          # [s] until the change bank's next candidate (glr.py)
    GLR_NEXT = 40           # ... the bank's slot it takes
    GLR_ODDS = 41           # log posterior odds of the likeliest jump not yet taken
    GLR_BEST = 42           # ... its row in the bank (-1: none)
    GLR_BACK = 43           # samples back to the start of the candidate taken (0: none)
    GLR_SINCE = 44          # [s] the likeliest jump's odds have been beyond 1
    UNSEEN = 45             # 1: the wall was not seen since it was learnt afresh (absence)
    CONTACT_FOUND_AT = 46   # the sample count the last contact was found at
    CONTACT_FROM_PRIOR = 47  # 1: the state before that contact held the place's prior


N_MEM = len(Mem)
# after the named slots: the change bank (glr.py), GLR_SLOTS candidates of GLR_WIDTH floats
# (active, d 2, C 3, Phi N_STATES x 2), then a scratch row of N_STATES
GLR_SLOTS = 12
GLR_WIDTH = 6 + 2 * N_STATES
GLR_BANK = N_MEM
GLR_TMP = GLR_BANK + GLR_SLOTS * GLR_WIDTH
N_MEM_ALL = GLR_TMP + N_STATES

# the sample record (``new_record``), one row a sample: z (4), u (4: setpoints, velocity
# errors), ul (update-law inputs), the earlier periods its readings repeat, prior x, prior P
R_Z, R_U, R_UL = 0, 4, 8
R_REP = R_UL + N_UL
R_X = R_REP + 1
R_P = R_X + N_STATES
N_REC = R_P + N_STATES * N_STATES

Z95 = 1.959963984540054  # two-sided 95 % quantile of the normal distribution

# Lateral stability assessment of one VehicleState, SI units and radians, REP-103 signs.
# "No boundary in that direction within the precomputed table" is boundary type NONE with the
# critical value +inf (left / upper) or -inf (right / lower); fields that do not apply to the level
# (for example the equilibrium when there is none) are NaN.

# level
uint8 STABLE=0          # on a stable equilibrium, margins and basin distance above their thresholds
uint8 LOW_MARGIN=1      # on a stable equilibrium, but a margin or the basin distance is below its threshold
uint8 SUBCRITICAL=2     # inputs in the subcritical band: stable focus inside an unstable limit cycle
uint8 UNSTABLE=3        # no stable equilibrium at these inputs, or the state is outside its basin
uint8 INVALID=4         # bad input (NaN, inf, V_x <= 0, ...); see reason; bypasses hysteresis
uint8 STALE=5           # no state received within the timeout
uint8 NOT_APPLICABLE=6  # speed below the lowest speed of the stability table

# boundary types
uint8 BOUNDARY_NONE=0         # no boundary in that direction within the table
uint8 BOUNDARY_SADDLE_NODE=1  # the stable equilibrium meets a saddle and both vanish (spin)
uint8 BOUNDARY_HOPF=2         # the stable focus loses stability at a Hopf point

std_msgs/Header header                 # stamp = time the assessment was made
uint64 sequence                        # increments by one per published status
builtin_interfaces/Time source_stamp   # header.stamp of the assessed VehicleState
uint64 source_sequence                 # sequence of the assessed VehicleState

uint8 level                            # one of the level constants above
string reason                          # human-readable explanation of the level

uint8 boundary_type_left               # boundary met when steering further left (increasing delta)
uint8 boundary_type_right              # boundary met when steering further right (decreasing delta)
uint8 boundary_type_lower              # boundary met when slowing down
uint8 boundary_type_upper              # boundary met when speeding up
float64 critical_steering_angle_left   # nearest delta above the current one where the equilibrium is lost [rad]; +inf if none
float64 critical_steering_angle_right  # nearest delta below the current one where the equilibrium is lost [rad]; -inf if none
float64 steering_margin                # distance to the nearer critical angle [rad]; > 0 inside a stable piece, < 0 outside (= -distance to the nearest stable piece)
float64 critical_speed_lower           # nearest V_x below the current one where the equilibrium is lost [m/s]; -inf if none
float64 critical_speed_upper           # nearest V_x above the current one where the equilibrium is lost [m/s]; +inf if none
float64 speed_margin                   # distance to the nearer critical speed [m/s], same sign convention

bool in_basin                          # the state lies in the basin of attraction of the stable equilibrium
float64 basin_distance                 # signed distance to the basin edge in the normalised state metric [-]; > 0 inside
float64 basin_depth                    # distance of the equilibrium itself to that edge [-] (what basin_distance is relative to); NaN if none
bool in_subcritical_region             # (delta, V_x) lies between the subcritical Hopf curve and the cycle-end curve

float64 equilibrium_sideslip_angle     # beta of the stable equilibrium the state belongs to [rad]; NaN if none
float64 equilibrium_yaw_rate           # r of that equilibrium [rad/s]; NaN if none
float64[2] eigenvalues_real            # real parts of its Jacobian eigenvalues [1/s]
float64[2] eigenvalues_imag            # imaginary parts [rad/s]
float64 front_utilisation              # |front axle force| / its peak force at the current state [-]
float64 rear_utilisation               # |rear axle force| / its peak force at the current state [-]

# ---- appended (issues 11 and 14); logs recorded before carry none of these fields
# limit kinds: which limit the car is near
uint8 LIMIT_NONE=0                     # no limit near (or not known)
uint8 LIMIT_SPIN=1                     # oversteer: loss of the equilibrium / basin (spin)
uint8 LIMIT_PLOUGH=2                   # understeer: the front axle at its grip limit (plough)
# axles
uint8 AXLE_NONE=0                      # no axle saturating (or not known)
uint8 AXLE_FRONT=1
uint8 AXLE_REAR=2

float64 time_to_loss_of_control        # predicted time until |beta| exceeds the loss bound with the inputs held [s]; +inf converging, NaN not computed
float64 lateral_acceleration_margin    # remaining lateral acceleration to the steady-state grip limit [m/s^2]; NaN unknown
uint8 limit_kind                       # one of the LIMIT_* constants above
uint8 saturating_axle                  # one of the AXLE_* constants above

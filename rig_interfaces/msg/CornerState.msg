# State of one suspension corner over a block of samples (see SuspensionState).
# Front corners are the paper's modified Macpherson geometry model; rear corners are
# linear (twist-beam) corners, for which the geometry fields below are 0 and
# `geometry_model` is false.
bool geometry_model              # true: Macpherson geometry model; false: linear corner
float64[] zs                     # body (sprung) vertical displacement at the corner [m], + up
float64[] theta                  # control-arm angle from static equilibrium [rad]
float64[] theta_dot              # control-arm angular velocity [rad/s]
float64[] theta_ddot             # control-arm angular acceleration [rad/s^2]
float64[] zu                     # unsprung (wheel centre) vertical displacement [m], + up
float64[] strut_length_change    # strut length minus its static length [m], + extension
float64[] strut_length_rate      # strut length rate [m/s]
float64[] d                      # relative displacement, sprung minus unsprung [m]
float64[] v                      # relative velocity, sprung minus unsprung [m/s]
float64[] camber                 # camber angle [rad], + top of the wheel outboard
float64[] caster                 # caster angle [rad], + top of the steering axis rearward
float64[] kingpin                # kingpin inclination [rad], + top of the axis inboard

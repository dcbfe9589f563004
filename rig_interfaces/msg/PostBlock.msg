# One rig actuator (post) over a block of consecutive samples.
# Every array holds the same number of samples, the sample count of the enclosing
# ActuatorState; sample k was taken at header.stamp + k * sample_period.

# Per-sample flag bits (uint8 bitmask in `flags`).
uint8 FLAG_NONE=0
uint8 FLAG_STROKE_LIMIT=1        # |displacement| reached the stroke limit
uint8 FLAG_VELOCITY_LIMIT=2      # |velocity| reached the velocity limit
uint8 FLAG_ACCELERATION_LIMIT=4  # |acceleration| reached the acceleration limit
uint8 FLAG_FAULT=128             # the post is in fault: the test was aborted

float64[] command_displacement   # commanded displacement [m], + up
float64[] command_velocity       # commanded velocity [m/s]
float64[] command_acceleration   # commanded acceleration [m/s^2]
float64[] displacement           # measured (servo output) displacement [m], + up
float64[] velocity               # measured velocity [m/s]
float64[] acceleration           # measured acceleration [m/s^2]
uint8[] flags                    # per-sample FLAG_* bitmask [-]

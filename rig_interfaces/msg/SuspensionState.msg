# Full-vehicle state on the rig, a block of `count` consecutive samples.
std_msgs/Header header           # stamp: time of the FIRST sample of the block; frame_id: "vehicle"
uint64 first_index               # index of the first sample since the test started [-]
float64 sample_period            # time between consecutive samples [s]
uint32 count                     # number of samples in every array of this block [-]
float64[] heave                  # body heave at the centre of gravity [m], + up
float64[] pitch                  # body pitch [rad], + nose down
float64[] roll                   # body roll [rad], + right side down
CornerState fl                   # front-left corner
CornerState fr                   # front-right corner
CornerState rl                   # rear-left corner
CornerState rr                   # rear-right corner

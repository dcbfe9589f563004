# State of the four posts of the rig, a block of `count` consecutive samples.
# Block size 1 gives one message per sample.
std_msgs/Header header           # stamp: time of the FIRST sample of the block; frame_id: "rig"
uint64 first_index               # index of the first sample since the test started [-]
float64 sample_period            # time between consecutive samples [s]
uint32 count                     # number of samples in every array of this block [-]
PostBlock fl                     # front-left post
PostBlock fr                     # front-right post
PostBlock rl                     # rear-left post
PostBlock rr                     # rear-right post

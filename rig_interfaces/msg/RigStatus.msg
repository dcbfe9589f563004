# Status of the rig (latched: published on change, transient-local).
uint8 IDLE=0
uint8 SETTLING=1                 # posts moving to the start position / vehicle settling
uint8 RUNNING=2
uint8 FINISHED=3
uint8 FAULT=4                    # test aborted by a limit breach, an abort request or an error

std_msgs/Header header           # stamp: time of the status change
uint8 state                      # one of the constants above
string state_name                # "idle", "settling", "running", "finished" or "fault"
string reason                    # human-readable reason, e.g. "post FL: stroke limit 0.1 m exceeded"
string test_id                   # id of the current / last test ("" if none)
string fault_post                # "fl", "fr", "rl", "rr", or "" when no post is at fault
string fault_limit               # "stroke", "velocity", "acceleration", or ""
float64 elapsed                  # test time since start [s]
uint64 samples                   # samples produced so far in this test [-]

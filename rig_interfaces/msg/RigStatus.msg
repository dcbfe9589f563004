# Status of the rig (latched, transient-local): published on every change and at 2 Hz while a test runs.
uint8 IDLE=0
uint8 SETTLING=1                 # posts moving to the start position / vehicle settling
uint8 RUNNING=2
uint8 FINISHED=3
uint8 FAULT=4                    # test aborted by a limit breach, an abort request or an error

std_msgs/Header header           # stamp: time of publication
uint8 state                      # one of the constants above
string state_name                # "idle", "settling", "running", "finished" or "fault"
string reason                    # human-readable reason, e.g. "post FL: stroke limit 0.1 m exceeded"
string test_id                   # id of the current / last test ("" if none)
string fault_post                # "fl", "fr", "rl", "rr", or "" when no post is at fault
string fault_limit               # "stroke", "velocity", "acceleration", or ""
float64 elapsed                  # test time since start [s]
uint64 samples                   # samples produced so far in this test [-]
float64 duration                 # planned test duration, start delay included [s] (0 before the first test)
float64 percent                  # elapsed / duration [%], 0 .. 100
float64 stroke_margin            # stroke limit minus the largest |post displacement| so far, over the 4 posts [m]
float64 velocity_margin          # velocity limit minus the largest |post velocity| so far [m/s]
float64 acceleration_margin      # acceleration limit minus the largest |post acceleration| so far [m/s^2]
string[] consumers               # consumers the rig follows (its parameter consumers)
uint64[] consumer_next_index     # per consumer (same order): next sample it reported on /rig/progress [-]
uint64[] consumer_written_index  # per consumer (same order): next sample it reported as durably held (the recorder:
                                 # in its bag; /rig/progress written_index) [-]

# Description of one rig test. Published latched (transient-local) on /rig/test and
# stored in every recorded bag. Unused fields keep their defaults.
string test_id                   # unique id of the test, e.g. "step-20261212T200000"
string profile                   # "step", "sine", "sweep", "bounce", "iso_shaping", "iso_psd", "drive_file"
string mode                      # post phasing: "heave", "pitch", "roll", "warp"
float64 amplitude                # displacement amplitude [m] (step height, sine amplitude)
float64 frequency                # sine frequency / sweep start frequency / bounce frequency [Hz]
float64 frequency_end            # sweep end frequency [Hz]
string sweep_type                # "log" or "linear"
string road_class                # ISO 8608 class "A" .. "H" (iso_* profiles)
float64 speed                    # vehicle speed over the road [m/s] (iso_* profiles)
float64 coherence                # left/right coherence of the road, 0 (independent) .. 1 (identical) [-]
uint32 seed                      # random seed (iso_* profiles) [-]
float64 duration                 # test duration [s]
float64 start_delay              # time at rest before the profile starts [s]
float64 sample_period            # sample period of the rig [s]
string drive_file                # path of a CSV of t, fl, fr, rl, rr [s, m] (drive_file profile)
string model                     # "full_vehicle" (default: body + 4 corners) or "corner" (the paper's 2-DOF corner)
builtin_interfaces/Time start_stamp   # time stamp of sample 0 (filled by the rig when the test starts)
string parameters_yaml           # every other parameter of the rig node, as YAML text

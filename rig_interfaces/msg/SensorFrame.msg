# The test's DAQ channels: seven accelerometers and two displacement sensors,
# a block of `count` consecutive samples per channel (block size 1: one sample).
# Accelerations are vertical, + up, gravity removed (as a DAQ zeroed at rest does).
std_msgs/Header header           # stamp: time of the FIRST sample of the block; frame_id: "vehicle"
uint64 first_index               # index of the first sample since the test started [-]
float64 sample_period            # time between consecutive samples [s]
uint32 count                     # number of samples in every array of this block [-]
float64[] acc_strut_fl           # 1. body, top of front-left strut [m/s^2]
float64[] acc_strut_fr           # 2. body, top of front-right strut [m/s^2]
float64[] acc_shock_rl           # 3. body, top of rear-left shock absorber [m/s^2]
float64[] acc_shock_rr           # 4. body, top of rear-right shock absorber [m/s^2]
float64[] acc_seat               # 5. floor under the driver's seat [m/s^2]
float64[] acc_cg                 # 6. body near the centre of gravity [m/s^2]
float64[] acc_hub_fl             # 7. front-left wheel hub (unsprung) [m/s^2]
float64[] disp_strut_fl          # 8. front-left suspension relative displacement d, string pot [m]
float64[] disp_strut_fr          # 9. front-right suspension relative displacement d, string pot [m]

# The paper's heave test (Sec 2): all four posts step 12.5 mm -- every value is the TestSpec default
# (rig_sim/rig/description.py); the step rises by the fastest minimum-jerk ramp the actuator limits allow.
profile: step

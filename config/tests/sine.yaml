# Heave sine, 5 mm at 2 Hz (fade-in over RigParameters.taper).
profile: sine
amplitude: 0.005
frequency: 2.0
duration: 10.0

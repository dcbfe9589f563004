# Roll sine: left posts up while right posts go down, 10 mm at 1.5 Hz.
profile: sine
mode: roll
amplitude: 0.01
frequency: 1.5
duration: 8.0

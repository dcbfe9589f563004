# Replay of a drive file (CSV t, fl, fr, rl, rr in s and m; relative path = relative to this file).
profile: drive_file
drive_file: drives/example.csv
duration: 4.0

# The paper campaign with the rig's servo posts (30 Hz, damping 0.7) between the road and the tyre instead of the
# ideal posts: the same design on the same five roads, so the difference per cell is the servo's effect.
#   python -m analysis all config/campaigns/paper_table3_servo.yaml -o out/table3_servo
#   python -m analysis report out/table3 --variant out/table3_servo
extends: paper_table3.yaml
name: paper_table3_servo
test:
  actuator: servo
  parameters:
    acceleration_limit: 200.0  # m/s^2 and m/s, the rig defaults: the servo smooths the road and stays below them
    velocity_limit: 2.0

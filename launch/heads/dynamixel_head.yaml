# Dynamixel pan-tilt stereo head: five X-series servos on one Protocol 2.0 bus (docs/dynamixel.md).
# Angles in degrees only in keys ending in _deg; zero_offset is the servo tick (0..4095) at joint
# angle 0; direction is the sign from joint angle to servo ticks (flip it if a joint turns the
# wrong way: a positive pan must turn the gaze left, a positive tilt raise it).
port: /dev/ttyUSB0          # overridden by port:=... on the command line
baud_rate: 1000000
retries: 2                  # extra tries per bus transaction
# reply_timeout_s: 0.1      # the longest wait for each reply (default: dynamixel-sdk's, about 34 ms)
error_budget: 5             # faults tolerated within error_window_s, then torque off (safe state)
error_window_s: 10.0
hardware_error_period_s: 0.1
reboot_timeout_s: 2.0
joints:
  neck_pan:      {id: 1, model: xm430-w350, direction: 1, zero_offset: 2048,
                  lower_deg: -120, upper_deg: 120,
                  profile_velocity_deg_s: 240, profile_acceleration_deg_s2: 1500}
  neck_tilt:     {id: 2, model: xm430-w350, direction: 1, zero_offset: 2048,
                  lower_deg: -45, upper_deg: 45,
                  profile_velocity_deg_s: 240, profile_acceleration_deg_s2: 1500}
  eye_tilt:      {id: 3, model: xm430-w350, direction: 1, zero_offset: 2048,
                  lower_deg: -10, upper_deg: 10,
                  profile_velocity_deg_s: 270, profile_acceleration_deg_s2: 20000}
  left_eye_pan:  {id: 4, model: xm430-w350, direction: 1, zero_offset: 2048,
                  lower_deg: -15, upper_deg: 15,
                  profile_velocity_deg_s: 270, profile_acceleration_deg_s2: 20000}
  right_eye_pan: {id: 5, model: xm430-w350, direction: 1, zero_offset: 2048,
                  lower_deg: -15, upper_deg: 15,
                  profile_velocity_deg_s: 270, profile_acceleration_deg_s2: 20000}

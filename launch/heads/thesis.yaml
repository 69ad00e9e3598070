# The thesis' head (§5.4, §5.5.2–5.5.3): the neck at the origin, the eyes on the neck's pivot at
# X = ±10 thesis units, eyes ±15° horizontally and ±10° vertically, the neck ±127° both ways.
# One thesis unit is 3.25 mm (cambio.experiment.thesis.UNIT_M), so the 20-unit baseline is a
# human 65 mm; the angles do not depend on that choice.
tilt_axis_offset: [0.0, 0.0, 0.0]
baseline: 0.065
joints:
  neck_pan: {lower_deg: -127, upper_deg: 127}
  neck_tilt: {lower_deg: -127, upper_deg: 127}
  eye_tilt: {lower_deg: -10, upper_deg: 10}
  left_eye_pan: {lower_deg: -15, upper_deg: 15}
  right_eye_pan: {lower_deg: -15, upper_deg: 15}

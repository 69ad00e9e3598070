# The default scene: a small room with a table and a few objects at different depths and
# heights in front of the agent, whose neck pivot is at the world origin looking along +x
# (eyes 0.10 m above it). Another agent, bob, sits across the table and looks back.
# World frame: x forward, y left, z up; metres. The floor is 1.2 m below the neck pivot.
objects:
  - {name: floor, shape: plane, size: [7.0, 6.0], position: [1.5, 0.0, -1.2], color: [0.55, 0.5, 0.44]}
  - {name: back_wall, shape: plane, size: [2.8, 6.0], position: [4.0, 0.0, 0.2],
     orientation_deg: [0, -90, 0], color: [0.78, 0.8, 0.82]}
  - {name: left_wall, shape: plane, size: [7.0, 2.8], position: [1.5, 3.0, 0.2],
     orientation_deg: [90, 0, 0], color: [0.72, 0.76, 0.7]}
  - {name: right_wall, shape: plane, size: [7.0, 2.8], position: [1.5, -3.0, 0.2],
     orientation_deg: [-90, 0, 0], color: [0.72, 0.76, 0.7]}
  - {name: picture, shape: plane, size: [0.8, 0.5], position: [2.2, 2.98, 0.45],
     orientation_deg: [90, 0, 0], color: [0.2, 0.45, 0.6]}
  - {name: table, shape: box, size: [0.9, 1.4, 0.05], position: [1.1, 0.0, -0.325], color: [0.55, 0.36, 0.2]}
  - {name: table_leg, shape: cylinder, radius: 0.05, height: 0.85, position: [1.1, 0.0, -0.775],
     color: [0.35, 0.24, 0.14]}
  - {name: yellow_ball, shape: sphere, radius: 0.05, position: [0.7, -0.12, -0.25], color: [0.95, 0.85, 0.1]}
  - {name: red_ball, shape: sphere, radius: 0.06, position: [0.95, 0.32, -0.24], color: [0.9, 0.1, 0.1]}
  - {name: green_box, shape: box, size: [0.12, 0.12, 0.24], position: [1.25, -0.3, -0.18],
     orientation_deg: [0, 0, 25], color: [0.15, 0.7, 0.25]}
  - {name: blue_cylinder, shape: cylinder, radius: 0.05, height: 0.3, position: [1.45, 0.05, -0.15],
     color: [0.15, 0.3, 0.9]}
  - {name: shelf, shape: box, size: [0.3, 1.0, 0.03], position: [3.84, -1.2, 0.35], color: [0.45, 0.3, 0.18]}
  - {name: purple_ball, shape: sphere, radius: 0.1, position: [3.8, -1.3, 0.465], color: [0.6, 0.2, 0.75]}
  - {name: orange_box, shape: box, size: [0.15, 0.2, 0.15], position: [3.8, -0.9, 0.44],
     orientation_deg: [0, 0, -15], color: [0.95, 0.5, 0.1]}
avatars:
  - name: bob
    position: [2.3, 1.0, 0.0]
    orientation_deg: [0, 0, 203.5]     # facing the agent
    joints_deg: {left_eye_pan: -0.7, right_eye_pan: 0.7}
overview:
  position: [-1.3, -1.6, 1.0]
  look_at: [1.3, 0.3, -0.3]
  fov_deg: 60
  width: 512
  height: 384
light: {direction: [-0.4, 0.3, 1.0], ambient: 0.35}
background: [0.1, 0.1, 0.12]

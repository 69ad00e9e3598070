# The meeting scene with two participants (bob across the table, carol on the agent's right):
# the group of agents the tests run (tests/test_agents_graph.py, tests/test_multihost.py), a
# third lighter than the packaged meeting's on a 2-core machine.
objects:
  - {name: floor, shape: plane, size: [6.0, 6.0], position: [1.0, 0.0, -1.2], color: [0.5, 0.48, 0.45]}
  - {name: back_wall, shape: plane, size: [2.8, 6.0], position: [3.5, 0.0, 0.2],
     orientation_deg: [0, -90, 0], color: [0.78, 0.8, 0.82]}
  - {name: left_wall, shape: plane, size: [6.0, 2.8], position: [1.0, 2.5, 0.2],
     orientation_deg: [90, 0, 0], color: [0.72, 0.76, 0.7]}
  - {name: table, shape: cylinder, radius: 0.6, height: 0.05, position: [1.0, 0.0, -0.325],
     color: [0.55, 0.36, 0.2]}
  - {name: table_leg, shape: cylinder, radius: 0.06, height: 0.85, position: [1.0, 0.0, -0.775],
     color: [0.35, 0.24, 0.14]}
  - {name: cup, shape: cylinder, radius: 0.04, height: 0.1, position: [0.8, 0.15, -0.25], color: [0.9, 0.9, 0.85]}
  - {name: notebook, shape: box, size: [0.2, 0.28, 0.02], position: [1.1, -0.25, -0.29],
     orientation_deg: [0, 0, 20], color: [0.8, 0.2, 0.15]}
avatars:
  - {name: bob, position: [2.0, 0.0, 0.0], orientation_deg: [0, 0, 180],
     color: [0.62, 0.45, 0.32], iris_color: [0.3, 0.2, 0.1]}
  - {name: carol, position: [1.0, -1.0, 0.0], orientation_deg: [0, 0, 90],
     color: [0.95, 0.8, 0.7], iris_color: [0.2, 0.4, 0.8]}
overview:
  position: [-0.9, -0.5, 0.9]
  look_at: [1.3, 0.1, -0.2]
  fov_deg: 60
  width: 512
  height: 384

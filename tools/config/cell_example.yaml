# The work cell of a real rig, in the arm's base frame (metres, degrees): `activepick pick --cell FILE`.
# These values are the simulated cell's (SceneConfig's defaults): measure your own.
box:                       # the bin: its frame sits at the inner floor's centre, z up
  xyz_m: [0.30, 0.0, -0.225]
  rpy_deg: [0.0, 0.0, 0.0]
  inner_size_m: [0.36, 0.28, 0.12]   # inner x, y and wall height
  wall_m: 0.01
table:                     # the table top's centre, z up
  xyz_m: [0.30, 0.0, -0.235]
  rpy_deg: [0.0, 0.0, 0.0]
  size_m: [1.2, 1.0]

# The paper's co-manipulative rig (Table I; docs/rig_geometry.md): two tendon-driven continuum arms
# on base plates 0.629 m apart, both pointing up, holding a Nitinol rod clamped to both tips.
# 16 generalized coordinates (4 + 4 + 6 free base + 2), 12 constraints, 3 actuated tendon pairs.
gravity: [0.0, 0.0, -9.81]
bodies:
  - name: arm1
    length: 0.4                    # m
    radius: 0.0009                 # m, spring-steel backbone
    density: 39317.0               # kg/m^3, effective: backbone + tendons + disks (Section V)
    youngs_modulus: 120.0e+9       # Pa
    poisson_ratio: 0.3
    damping: 2.7e+8                # Kelvin-Voigt viscosity, Pa*s: eta/E = 2.25 ms, 2 % on mode 1
    strain: {modes: [ky, kz], order: 1}   # linear bending in two planes: 4 coordinates
    quadrature_points: 7
    base: {position: [0.0, 0.0, 0.0], rotation_rpy: [0.0, -1.5707963267948966, 0.0]}  # local x = +z
  - name: arm2
    length: 0.4
    radius: 0.0009
    density: 39317.0
    youngs_modulus: 120.0e+9
    poisson_ratio: 0.3
    damping: 2.7e+8
    strain: {modes: [ky, kz], order: 1}
    quadrature_points: 7
    # mounted facing arm1 (turned 180 deg about the vertical): local x = +z, local y = -y
    base: {position: [0.629, 0.0, 0.0], rotation_rpy: [0.0, -1.5707963267948966, 3.141592653589793]}
  - name: rod
    length: 0.22
    radius: 0.0008
    density: 6450.0
    youngs_modulus: 50.0e+9
    poisson_ratio: 0.3
    damping: 1.1e+8                # same eta/E as the arms
    strain: {modes: [ky, kz], order: 0}   # constant bending in two planes: 2 coordinates
    quadrature_points: 7
    base: free                     # 6-DOF base, seated on arm1's tip
joints:
  - {type: fixed, a: arm1:tip, b: rod:base}
  # the rod arrives at arm2's tip pointing down into it: its frame is arm2's turned by pi about z
  - {type: fixed, a: arm2:tip, b: rod:tip, offset_rpy: [0.0, 0.0, 3.141592653589793]}
tendons:
  # (y, z) offsets in the section, r_t = 1.8 mm; a positive tension pulls the tendon at +offset
  - {name: u1, body: arm1, offset: [0.0, -0.0018]}   # xz-plane: bends arm1 toward arm2 (+x)
  - {name: u2, body: arm1, offset: [0.0018, 0.0]}    # yz-plane: bends arm1 toward +y
  - {name: u3, body: arm2, offset: [0.0, -0.0018]}   # xz-plane: bends arm2 toward arm1 (-x)
  - {name: u4, body: arm2, offset: [0.0018, 0.0], actuated: false}  # yz-plane pair, not driven
task_point: {body: rod, X: 0.11}   # the rod's midpoint

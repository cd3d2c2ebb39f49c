# The article's section 3.3 but for one value: a 10 s figure-eight period instead of the printed 1 s
# (X_d = cos(2 pi t / 10), Y_d = sin(4 pi t / 10)); see docs/reproduction.md for why.
# Values not listed take the defaults of each node's parameter dataclass (docs/parameters.md).
/**:
  ros__parameters:
    attitude_rate: 1000.0        # lockstep, attitude loop and physics tick [Hz] (Euler 1 ms, 3.3)
    position_rate: 1000.0        # position loop [Hz]
    nominal_mass: 0.0315         # m_bar = 0.063 / 2 [kg]
    nominal_inertia: [2.9e-5, 3.585e-5, 5.0e-5]   # I_bar = I / 2 [kg m^2]
    gravity_feedforward: false   # the article feeds no gravity forward

simulator:
  ros__parameters:
    duration: 65.0               # take-off 0-5 s, figure eight 5-65 s [s]
    physics_dt: 0.001            # Euler solver, fixed step 1 ms
    integrator: euler
    initial_position: [1.0, 0.0, 0.0]   # the start point of the eight (X_d(5 s) = A)
    vehicle:
      mass: 0.063                # base mass [kg]; scaled by the scenario
      inertia: [5.8e-5, 7.17e-5, 1.0e-4]
      air_density: 1.184
      drag_coefficients: [1.0, 1.0, 1.0]
      aero_restoring: 0.001      # K_c
      k_res: 0.001
    scenario:                    # 1.2 m, 1.2 I_b until 35 s, then 1.0
      initial_mass_scale: 1.2
      initial_inertia_scale: 1.2
      event_time: [35.0]
      event_mass_scale: [1.0]
      event_inertia_scale: [1.0]
      event_ramp: [0.0]

trajectory_generator:
  ros__parameters:
    kind: figure_eight
    takeoff_height: 1.1
    takeoff_time: 5.0
    amplitude_x: 1.0
    amplitude_y: 1.0
    period: 10.0                 # the only difference from paper.yaml
    yaw: 0.7853981633974483      # phi_d = pi / 4

position_controller:
  ros__parameters:
    mode: case1
    reference_model:
      omega_n: 5.0
      damping: 1.1
    lyapunov_q: 1.0              # Q = I_6
    nn:
      hidden: 50                 # N2
      gamma_w: 10.0
      gamma_v: 1.0e-8
      sigma_w: 1.0e-3
      sigma_v: 1.0e-3
      init: zeros                # V(0) = 0, W(0) = 0
    case2:
      gamma_theta: 100.0
      sigma_theta: 1.0e-5
      initial_gains: zero        # the article's first Case II run; "baseline" for Figs 11-12

flatness_converter:
  ros__parameters: {}

attitude_controller:
  ros__parameters:
    mode: mrac_nn

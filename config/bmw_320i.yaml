# vehstab preset "bmw_320i": a car that understeers, fitted to CommonRoad's BMW 320i.
# Source: CommonRoad vehicle models (PyPI commonroad-vehicle-models, BSD; M. Althoff et al.,
# "CommonRoad: Composable benchmarks for motion planning on roads", IEEE IV 2017), vehicle
# parameter set 2 (parameters_vehicle2, a BMW 320i): mass, yaw inertia and axle distances of the
# set; the set's magic-formula tyre (ADAMS handbook coefficients) on both axles, lumped per axle
# at the multi-body model's static axle loads (5852.1 N front, 4873.1 N rear: 54.6 % on the
# front axle, sprung mass split by l_f/l_r plus each axle's unsprung mass, g = 9.81 m/s^2).
# At zero camber and slip the package's curve is exactly this project's magic formula with
# B = -p_ky1 / (p_cy1 p_dy1), C = p_cy1, E = p_ey1, D = -p_dy1 F_z,axle (sign convention flipped);
# the least-squares fit in bench/experiments/fit_bmw_320i.py confirms it (rms residual < 1e-12 N).
# mu_ref = p_dy1, the tyre's friction; mu = 1.05, a dry road. Same tyres front and rear with more
# load on the front than l_r / L: the front saturates first, the car ploughs (terminal
# understeer) and has no fold on its stable branch at ordinary speeds (docs/new_vehicle.md).
# ROS parameter-file form: read by the nodes (--ros-args --params-file) and by `vehstab --config`.
# Only the `model` section identifies a region file (its hash); the other sections are node settings.
/**:
  ros__parameters:
    preset: bmw_320i             # this preset's name (region file <preset>.vsr; summaries)
    model:
      vehicle:
        mass: 1093.3                 # m [kg] (parameters_vehicle2: 74.91452 lb s^2/ft)
        yaw_inertia: 1791.6          # I_z [kg m^2] (sprung mass yaw inertia, 1321.416 lb ft s^2)
        front_axle_distance: 1.1562  # l_f, centre of gravity to front axle [m] (3.793293 ft)
        rear_axle_distance: 1.4227   # l_r, centre of gravity to rear axle [m] (4.667707 ft)
      tyre_front:                    # Pacejka magic formula, lumped axle, identified at mu_ref
        b: 15.472                    # stiffness factor [1/rad]: -p_ky1 / (p_cy1 p_dy1)
        c: 1.3507                    # shape factor [-]: p_cy1
        d: -6138.3                   # peak factor [N]: -p_dy1 x 5852.1 N static front axle load
        e: -0.0074722                # curvature factor [-]: p_ey1
      tyre_rear:
        b: 15.472
        c: 1.3507
        d: -5111.4                   # -p_dy1 x 4873.1 N static rear axle load
        e: -0.0074722
      road:
        mu: 1.05                     # tyre-road friction of this preset [-] (dry road)
        mu_ref: 1.0489               # friction at which the tyre coefficients were identified [-] (p_dy1)
      region:                        # the precomputed region's table (defaults: docs/config.md)
        steering_angle_max: 0.4      # |delta| <= 0.4 rad: the grip peak down to about 8 m/s [rad]
        speed_min: 2.5               # lowest effective speed V_eff = V_x sqrt(mu_ref / mu) [m/s]
        speed_max: 90.0              # highest effective speed [m/s]
        rows: 121                    # coarser than the default 181: set-up time (docs/new_vehicle.md)
        columns: 81                  # default 121
        basin_steering_step: 0.005   # default 0.002 [rad]
        basin_speeds: 30             # default 40
        loss_of_control_sideslip_angle: 0.3  # |beta| beyond which control is lost [rad] (prediction)
# ---- node settings: one entry per node (/**/<node>, any namespace), parameter names without the
# node's name; never part of the model hash; every key documented in docs/config.md.
# Topics are not parameters: relative names (vehstab/state, ...), moved by namespaces
# (--ros-args -r __ns:=/car1) and remapping (-r vehstab/state:=/x); docs/nodes.md.
/**/simulator:
  ros__parameters:
    rate: 100.0                          # state publishing rate = 1 / integration step [Hz]
    real_time_factor: 1.0                # simulated s per wall s; 0 = free-run [-]
    duration: 0.0                        # end after this simulated time; 0 = never [s]
    linger_time: 1.0                     # stay this long after the last state of a run [s]
    wait_for_subscribers: 0              # state subscriptions to wait for before starting
    wait_timeout: 10.0                   # longest wait for those subscribers [s]
    publish_clock: true                  # publish rosgraph_msgs/Clock on /clock
    frame_id: base_link                  # header.frame_id of the states
    qos:
      reliability: reliable              # reliability of the state publisher
      depth: 100                         # KEEP_LAST depth of the state publisher
    mu: 0.0                              # nominal road friction; 0 = model.road.mu [-]
    publish_friction: true               # publish the nominal friction in friction_coefficient
    max_acceleration: 3.0                # largest |dV/dt| following a commanded speed [m/s^2]
    max_substep: 0.01                    # longest RK4 substep [s]
    initial_sideslip_angle: 0.0          # beta at the start [rad]
    initial_yaw_rate: 0.0                # r at the start [rad/s]
    spin_out_sideslip_angle: 0.6         # |beta| beyond which the car has spun out [rad]
    spin_policy: hold                    # after a spin-out: hold (keep the state) or reset
    noise:
      sideslip_angle_stddev: 0.0         # sigma of Gaussian noise on the published beta [rad]
      yaw_rate_stddev: 0.0               # sigma of Gaussian noise on the published r [rad/s]
      seed: 0                            # seed of the noise generator
    outputs: vehicle_state               # vehicle_state, car (Odometry + Imu + steering) or both
    car:                                 # the car topics (outputs car/both; docs/integration.md)
      odom_frame_id: odom                # header.frame_id of the odometry
      child_frame_id: base_link          # the twist's frame (and the IMU's)
      at_rear_axle: true                 # twist at the rear axle (Autoware's base_link), else at the CG
      noise:
        speed_stddev: 0.0                # V_x noise sigma [m/s]
        lateral_velocity_stddev: 0.0     # v_y noise sigma [m/s]
        yaw_rate_stddev: 0.0             # yaw rate noise sigma [rad/s]
        yaw_rate_bias: 0.0               # IMU yaw rate bias [rad/s]
        lateral_acceleration_stddev: 0.0 # IMU a_y noise sigma [m/s^2]
        lateral_acceleration_bias: 0.0   # IMU a_y bias [m/s^2]
        steering_stddev: 0.0             # steering angle noise sigma [rad]
        steering_bias: 0.0               # steering angle bias [rad]
    true_vehicle:
      mass_factor: 1.0                   # simulated mass / preset mass
      yaw_inertia_factor: 1.0            # simulated I_z / preset I_z
      tyre_b_factor: 1.0                 # simulated / preset tyre B
      tyre_d_factor: 1.0                 # simulated / preset tyre D
      mu_factor: 1.0                     # friction the tyres see / nominal friction
    manoeuvre:
      type: ramp_steer                   # built-in manoeuvre
      speed: 20.0                        # V_x [m/s]
      steering_angle: 0.0                # delta: constant, step target, speed_ramp, friction_step [rad]
      start_time: 1.0                    # start of the step, ramp or sine [s]
      rate: 0.01                         # ramp_steer: d delta/dt, signed [rad/s]
      max_steering_angle: 0.3            # ramp_steer: |delta| where the ramp stops [rad]
      rise_time: 0.0                     # step_steer: duration of the change; 0 = jump [s]
      amplitude_factor: 2.0              # sine_with_dwell: amplitude / critical steering angle
      frequency: 0.7                     # sine_with_dwell: frequency [Hz]
      dwell_time: 0.5                    # sine_with_dwell: dwell at the second peak [s]
      final_speed: 30.0                  # speed_ramp: speed after the ramp [m/s]
      acceleration: 2.0                  # speed_ramp: |dV/dt| [m/s^2]
      patch_mu: 0.15                     # friction_step: friction on the patch [-]
      patch_start_time: 3.0              # friction_step: entry into the patch [s]
      patch_duration: 0.0                # friction_step: time on the patch; 0 = to the end [s]
/**/monitor:
  ros__parameters:
    use_friction_topic: false            # friction from std_msgs/Float64 on vehstab/friction_estimate, not the states'
    region_file: ""                      # "" = installed <preset>.vsr, else cache, else computed
    cache_directory: ""                  # "" = $VEHSTAB_CACHE_DIR or ~/.cache/vehstab/regions
    quick_region: false                  # compute a missing region on the coarse quick grid
    state_reliability: auto              # auto (follow the publishers), reliable, best_effort
    state_depth: 100                     # KEEP_LAST depth of the state subscription
    qos:
      reliability: reliable              # reliability of the status publisher
      depth: 100                         # KEEP_LAST depth of the status publisher
    unstable_delay: 0.0                  # UNSTABLE reported once it held this long (0.1: equal-FA setting) [s]
    hold_time: 0.3                       # hysteresis: a milder level must hold this long [s]
    stale_timeout: 0.5                   # STALE after this long without a state [s]
    diagnostics_period: 1.0              # period of /diagnostics [s]
    steering_margin_fraction: 0.1        # LOW_MARGIN below this fraction of the critical angle [-]
    speed_margin_threshold: 1.0          # LOW_MARGIN below this speed margin [m/s]
    basin_depth_fraction: 0.5            # LOW_MARGIN below this fraction of the basin depth [-]
    grip_margin_fraction: 0.1           # LOW_MARGIN (plough) below this fraction of the grip limit [-]
    mu_interval: [0.1, 1.0]              # friction range of the worst case when mu is unknown [-]
    mu_samples: 10                       # friction values scanned
    sideslip_sigma_factor: 2.0           # k: worst case over beta +- k sideslip_angle_stddev
    warning_rule: static                 # static, or predictive: UNSTABLE only with loss predicted within the horizon
    prediction_horizon: 1.5              # predictive rule: UNSTABLE when the time to loss is at most this [s]
    predict: false                       # also compute time_to_loss_of_control under the static rule
/**/estimator:                           # the estimator node (docs/config.md)
  ros__parameters:
    frame_id: base_link                  # header.frame_id of the states
    input_reliability: auto              # auto (follow the publishers), reliable, best_effort
    input_depth: 100                     # KEEP_LAST depth of the input subscriptions
    qos:
      reliability: reliable              # reliability of the state publisher
      depth: 100                         # KEEP_LAST depth of the state publisher
    diagnostics_period: 1.0              # period of /diagnostics [s]
    sideslip_process_stddev: 0.02        # process noise density of beta [rad/sqrt(s)]
    yaw_rate_process_stddev: 0.1         # process noise density of r [rad/s/sqrt(s)]
    yaw_rate_stddev: 0.005               # yaw-rate measurement noise [rad/s]
    lateral_acceleration_stddev: 1.0     # a_y measurement noise (sensor, roll, bank) [m/s^2]
    initial_sideslip_stddev: 0.05        # 1-sigma of beta at a (re)start [rad]
    initial_yaw_rate_stddev: 0.05        # 1-sigma of r at a (re)start [rad/s]
    sideslip_stddev_scale: 1.0           # factor on the reported beta 1-sigma [-]
    min_speed: 3.0                       # below this V_x the kinematic sideslip is reported [m/s]
    max_step: 0.5                        # a longer time step restarts the filter [s]
    max_substep: 0.01                    # longest Euler prediction substep [s]
    max_sideslip_angle: 0.5              # clamp of |beta| [rad]
    front_combined_slip: 0.0             # front curve x (1 - c_f |a_x|), identified [s^2/m]; 0 = off
    rear_combined_slip: 0.0              # rear curve x (1 - c_r |a_x|), identified [s^2/m]; 0 = off
    longitudinal_acceleration_time_constant: 0.05  # low-pass of dV_x/dt, the a_x used [s]
/**/bringup:
  ros__parameters:
    scenario: vehicle_state              # vehicle_state, or stack: car topics -> estimator -> monitor
    output_directory: out                # directory of summary.json
    after_spin: 1.0                      # simulated time to go on after the spin [s]
    max_duration: 60.0                   # end without a spin after this simulated time [s]
    wall_timeout: 600.0                  # wall-clock limit of the whole run [s]
    executor: events                     # events | single_threaded | multi_threaded
    threads: 2                           # threads of the multi_threaded executor
    queue_depth: 1000                    # state/status queues inside the bring-up

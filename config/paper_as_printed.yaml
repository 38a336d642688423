# vehstab preset "paper_as_printed": Table 2 exactly as printed (l_r = 1.9 m).
# Single-track model of Kumar et al. (wet road), Table 1 tyres, Table 2 vehicle with the rear axle
# distance as printed. This preset has saddle-node bifurcations only (no Hopf point); see
# docs/reproduction/ and config/vehicle.yaml. SI units, radians.
# ROS parameter-file form: read by the nodes (--ros-args --params-file) and by `vehstab --config`.
# Only the `model` section identifies a region file (its hash); the other sections are node settings.
/**:
  ros__parameters:
    preset: paper_as_printed     # this preset's name (region file <preset>.vsr; summaries)
    model:
      vehicle:
        mass: 1650.0                 # m [kg]
        yaw_inertia: 2280.0          # I_z [kg m^2]
        front_axle_distance: 1.16    # l_f, centre of gravity to front axle [m]
        rear_axle_distance: 1.9      # l_r, centre of gravity to rear axle [m]
      tyre_front:                    # Pacejka magic formula, lumped axle, identified at mu_ref
        b: 11.275                    # stiffness factor [1/rad]
        c: 1.56                      # shape factor [-]
        d: -2574.7                   # peak factor [N]; negative: force opposes slip (paper's sign)
        e: -1.999                    # curvature factor [-]
      tyre_rear:
        b: 18.631
        c: 1.56
        d: -1749.7
        e: -1.7908
      road:
        mu: 0.3                      # tyre-road friction of this preset [-] (wet road)
        mu_ref: 0.3                  # friction at which the tyre coefficients were identified [-]
      region:                        # the precomputed region's table (optional; these are the defaults)
        steering_angle_max: 0.3      # table covers |delta| <= this [rad]
        speed_min: 2.5               # lowest effective speed V_eff = V_x sqrt(mu_ref / mu) [m/s]
        speed_max: 90.0              # highest effective speed [m/s]
        rows: 181                    # speeds of the steering structure (geometric)
        columns: 121                 # steering angles of the speed structure (dense near 0)
        basin_steering_step: 0.002   # spacing of the basin grid in |delta| [rad]
        basin_speeds: 40             # speeds of the basin grid (geometric)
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

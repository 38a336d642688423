"""Simulation of a 'true' vehicle, manoeuvres, the production envelope baseline and the early-warning evaluation."""

from .car_sensors import CarSensorOptions, CarSignals, CarSensors
from .envelope import (
    EnvelopeOptions, EnvelopeResult, EnvelopeSample, EnvelopeMonitor, yaw_rate_bound,
    sideslip_rate, phase_plane_index, check_envelope
)
from .evaluation import (
    LOSS_OF_CONTROL_SIDESLIP_ANGLE, TERMINAL_UNDERSTEER_UTILISATION,
    TERMINAL_UNDERSTEER_YAW_FRACTION, TERMINAL_UNDERSTEER_MIN_DURATION,
    TERMINAL_UNDERSTEER_LOSS_GUARD, WARNING_HOLD_TIME, FALSE_ALARM_GUARD, FALSE_ALARM_REARM,
    loss_of_control_time, peak_slip_angle, terminal_understeer_time, path_curvature_deficit_time,
    ground_truth, hold_warning, episode_onsets, lead_times, false_alarm_count, AssessmentTrace,
    assess_trace, trace_levels, WARNING_LEVELS, RunLayout, hold_warning_runs, on_delay_runs,
    onset_index_runs, lead_times_runs, false_alarm_count_runs, poisson_rate_interval, lead_at_rate
)
from .manoeuvres import (
    Manoeuvre, Constant, StepSteer, RampSteer, SineWithDwell, SpeedRamp, FrictionStep, Tabulated,
    MANOEUVRES, SETTINGS_KINDS, critical_steering_angle, manoeuvre_from_settings
)
from .plant_commonroad import (
    PLANT_PACKAGE, PLANT_PACKAGE_VERSION, NOMINAL_FRICTION, PLANT_GRAVITY, PlantStatus,
    PlantCommand, PlantRun, PlantCar, plant_car, front_peak_slip_angle, command_from, wheel_loads,
    run_key, simulate_plant, run_cached, run_many, plant_available
)
from .simulation import (
    SPIN_OUT_SIDESLIP_ANGLE, Inputs, InputSource, SpinPolicy, SimulationOptions, TrueVehicle,
    Sample, VehicleSimulator, Trajectory, simulate, rhs_varying_speed, CommandInputs, WithFriction,
    speed_tracking_acceleration
)
from .stanford_envelope import (
    StanfordEnvelopeOptions, StanfordEnvelopeResult, StanfordEnvelopeSample,
    StanfordEnvelopeMonitor, stanford_yaw_rate_bound, rear_slip_angle, check_stanford_envelope
)

__all__ = [
    'CarSensorOptions', 'CarSignals', 'CarSensors', 'EnvelopeOptions', 'EnvelopeResult',
    'EnvelopeSample', 'EnvelopeMonitor', 'yaw_rate_bound', 'sideslip_rate', 'phase_plane_index',
    'check_envelope', 'LOSS_OF_CONTROL_SIDESLIP_ANGLE', 'TERMINAL_UNDERSTEER_UTILISATION',
    'TERMINAL_UNDERSTEER_YAW_FRACTION', 'TERMINAL_UNDERSTEER_MIN_DURATION',
    'TERMINAL_UNDERSTEER_LOSS_GUARD', 'WARNING_HOLD_TIME', 'FALSE_ALARM_GUARD',
    'FALSE_ALARM_REARM', 'loss_of_control_time', 'peak_slip_angle', 'terminal_understeer_time',
    'path_curvature_deficit_time', 'ground_truth', 'hold_warning', 'episode_onsets', 'lead_times',
    'false_alarm_count', 'AssessmentTrace', 'assess_trace', 'trace_levels', 'WARNING_LEVELS',
    'RunLayout', 'hold_warning_runs', 'on_delay_runs', 'onset_index_runs', 'lead_times_runs',
    'false_alarm_count_runs', 'poisson_rate_interval', 'lead_at_rate',
    'Manoeuvre', 'Constant', 'StepSteer', 'RampSteer', 'SineWithDwell', 'SpeedRamp',
    'FrictionStep', 'Tabulated', 'MANOEUVRES', 'SETTINGS_KINDS', 'critical_steering_angle',
    'manoeuvre_from_settings', 'PLANT_PACKAGE', 'PLANT_PACKAGE_VERSION', 'NOMINAL_FRICTION',
    'PLANT_GRAVITY', 'PlantStatus', 'PlantCommand', 'PlantRun', 'PlantCar', 'plant_car',
    'front_peak_slip_angle', 'command_from', 'wheel_loads', 'run_key', 'simulate_plant',
    'run_cached', 'run_many', 'plant_available', 'SPIN_OUT_SIDESLIP_ANGLE', 'Inputs',
    'InputSource', 'SpinPolicy', 'SimulationOptions', 'TrueVehicle', 'Sample', 'VehicleSimulator',
    'Trajectory', 'simulate', 'rhs_varying_speed', 'CommandInputs', 'WithFriction',
    'speed_tracking_acceleration', 'StanfordEnvelopeOptions', 'StanfordEnvelopeResult',
    'StanfordEnvelopeSample', 'StanfordEnvelopeMonitor', 'stanford_yaw_rate_bound',
    'rear_slip_angle', 'check_stanford_envelope'
]

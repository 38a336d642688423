"""Sideslip estimation and model identification from driving logs: log reading, the robust tyre fit, the identification and its sensitivities, the combined-slip factor, the online EKF and its friction state, its tuning, identification jointly with the EKF without a measured sideslip angle, the frozen linear baseline, and writing a preset."""

from .baseline import (
    BaselineConstants, BaselineNoise, SOURCE_CONSTANTS, baseline_noise, run_baseline
)
from .combined import MIN_FACTOR, MAX_COEFFICIENT, combined_slip_factor
from .estimator import (
    EstimatorStatus, FrictionStatus, EstimatorSettings, SideslipEstimate, SideslipEstimator, EstimatorSlot, EstimateTrace,
    run_estimator
)
from .identify import (
    IdentifyOptions, AxleSamples, AxleFit, Identification, axle_samples, fit_axle, identify,
    with_yaw_inertia
)
from .friction import FrictionSettings, FrictionEstimator
from .joint import JointResult, identify_joint
from .logdata import (
    GapPolicy, DrivingLog, REQUIRED_COLUMNS, SIDESLIP_COLUMNS, read_csv_log, log_from_arrays
)
from .mcaplog import STATE_TYPE, IMU_TYPE, read_mcap_log
from .presetfile import write_preset, estimator_settings, ZERO_ALLOWED
from .sensitivity import SensitivityRow, critical_angles, sensitivities
from .tuning import TuningResult, tune_estimator
from .tyrefit import (
    FitMode, TyrePriors, FitSettings, peak_slip_angle, fit_tyre, combined_coefficient,
    bootstrap_peaks, PeakInterval
)

__all__ = [
    'BaselineConstants', 'BaselineNoise', 'SOURCE_CONSTANTS', 'baseline_noise', 'run_baseline',
    'MIN_FACTOR', 'MAX_COEFFICIENT', 'combined_slip_factor', 'FrictionStatus',
    'FrictionSettings', 'FrictionEstimator', 'ZERO_ALLOWED', 'combined_coefficient',
    'EstimatorStatus', 'EstimatorSettings', 'SideslipEstimate', 'SideslipEstimator', 'EstimatorSlot',
    'EstimateTrace', 'run_estimator', 'IdentifyOptions', 'AxleSamples', 'AxleFit',
    'Identification', 'axle_samples', 'fit_axle', 'identify', 'with_yaw_inertia', 'JointResult',
    'identify_joint', 'GapPolicy', 'DrivingLog', 'REQUIRED_COLUMNS', 'SIDESLIP_COLUMNS',
    'read_csv_log', 'log_from_arrays', 'STATE_TYPE', 'IMU_TYPE', 'read_mcap_log', 'write_preset',
    'estimator_settings', 'SensitivityRow', 'critical_angles', 'sensitivities', 'TuningResult',
    'tune_estimator', 'FitMode', 'TyrePriors', 'FitSettings', 'peak_slip_angle', 'fit_tyre',
    'bootstrap_peaks', 'PeakInterval'
]

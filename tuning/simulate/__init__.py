"""The nonlinear closed loop: the plant's one right-hand side, runs, metrics and scenarios."""

from ._simulate import closed_loop_dynamics, plant_flow, loop_flow, plant_ode, loop_ode, \
    SETTINGS_COLUMNS, \
    SimulationSettings, Reference, StepMetrics, TrackingMetrics, SimulationRun, \
    simulate_closed_loop, simulate_from_state, step_metrics, tracking_metrics, MAX_SAMPLES, \
    SCENARIOS, ScenarioResult, run_scenario, default_duration, default_start, \
    PAPER_TARGETS_DEG, PAPER_PAYLOADS, PAPER_PAYLOAD_TARGET_DEG, PAPER_SINES_DEG, \
    linear_step_info, stick_slip_function, stick_slip_callables, FRICTION_METRICS, \
    friction_description, simulation_flags
from ._stickslip import StickSlipTrajectory, integrate_stick_slip, FORWARD, BACKWARD, STUCK, \
    Constant, at_rest

__all__ = ["closed_loop_dynamics", "plant_flow", "loop_flow", "plant_ode", "loop_ode",
           "SETTINGS_COLUMNS",
           "SimulationSettings", "Reference", "StepMetrics", "TrackingMetrics", "SimulationRun",
           "simulate_closed_loop", "simulate_from_state", "step_metrics", "tracking_metrics",
           "MAX_SAMPLES", "SCENARIOS", "ScenarioResult", "run_scenario", "default_duration",
           "default_start", "PAPER_TARGETS_DEG", "PAPER_PAYLOADS", "PAPER_PAYLOAD_TARGET_DEG",
           "PAPER_SINES_DEG", "linear_step_info", "stick_slip_function", "stick_slip_callables",
           "FRICTION_METRICS", "friction_description", "StickSlipTrajectory",
           "integrate_stick_slip", "FORWARD", "BACKWARD", "STUCK", "simulation_flags",
           "Constant", "at_rest"]

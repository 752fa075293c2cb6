"""Reduced plant (eq. 1), delays, noise and disturbance scenarios; deterministic by seed."""

from gcs.sim.disturbance import SCENARIOS, Scenario, make_disturbance
from gcs.sim.params import PlantParams, load_plant_preset
from gcs.sim.plant import Plant, TrueState, wrap_angle
from gcs.sim.trial import run_trial
from gcs.sim.world import FlightState, World

__all__ = [
    "SCENARIOS", "Scenario", "make_disturbance", "PlantParams", "load_plant_preset",
    "Plant", "TrueState", "wrap_angle", "run_trial", "FlightState", "World",
]

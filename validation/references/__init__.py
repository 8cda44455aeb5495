"""Independent reference solvers (numpy/scipy only) for the linear Euler-Bernoulli beam."""
from .beam_analytic import (base_excitation_tip_amplitude, base_excitation_tip_response,
                            cantilever_beta_l, cantilever_natural_frequencies_hz)
from .beam_fd import simulate_base_driven, simulate_beam, simulate_tip_force

__all__ = ["cantilever_beta_l", "cantilever_natural_frequencies_hz",
           "base_excitation_tip_response", "base_excitation_tip_amplitude",
           "simulate_beam", "simulate_base_driven", "simulate_tip_force"]

"""Running episodes and evaluations in simulation."""

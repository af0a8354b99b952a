"""Where this package's identification/design code gets the network model from (interim)."""
from selfsense._interim_network import Circuit, Supply, forward, solve_capacitance

__all__ = ["Circuit", "Supply", "forward", "solve_capacitance"]

"""The stochastic 2-D multi-robot trial simulator."""

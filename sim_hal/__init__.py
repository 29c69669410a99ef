"""Simulated devices that speak the real wires, and the simulated worlds."""

"""Simulation: the truck of Section 5.1, closed-loop scenarios, Monte Carlo, peers' baselines."""

"""Gain tuning: particle swarm (numpy) and differential evolution (scipy) over SIL runs."""

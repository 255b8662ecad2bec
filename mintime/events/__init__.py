"""Solving an event: the minimum-time run, its first guess, the driven manoeuvres, the
forward simulation, rigid against compliant, and the result files."""

"""Studies of a setup: sweeps over vehicle values, the sensitivities of a score and the
g-g-v envelope."""

"""Fitting the model to logs: correlate, its first guess, the ranking of candidate effects and
their significance, look-alike separation, fitted vehicle files, synthetic logs and the
report files."""

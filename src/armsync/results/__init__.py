"""A run's result as data, and its files: time series, units, versions, reading it back."""

"""Many runs: sweeps, comparisons of velocity sources, gain sweeps, on processes or Dask."""

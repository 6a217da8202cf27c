"""Analysis of results: metrics and stability bounds."""

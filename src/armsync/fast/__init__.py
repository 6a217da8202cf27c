"""Compiled (numba) hot path for the closed-form two-link arm."""

"""The trapezoidal rectilinear path."""

from __future__ import annotations

import numpy as np
import pytest

from armsync.models.path import TrapezoidalPath


def paper_path(**kw: float) -> TrapezoidalPath:
    args = {"x_start": (0.2, 0.2), "x_end": (0.1, -0.6), "t_f": 25.0, "t_c": 5.0, "v_max": 1.0}
    args.update(kw)
    return TrapezoidalPath(**args)  # type: ignore[arg-type]


def test_end_points_rest_and_speeds() -> None:
    p = paper_path()
    L = np.hypot(0.1, 0.8)
    assert p.length == pytest.approx(L)
    assert p.cruise_speed == pytest.approx(L / 20.0)
    x, dx, ddx = p(0.0)
    assert np.allclose(x, [0.2, 0.2]) and np.allclose(dx, 0) and np.linalg.norm(ddx) == \
        pytest.approx(L / 100.0)
    for t in (25.0, 27.0, 1e3):
        x, dx, ddx = p(t)
        assert np.allclose(x, [0.1, -0.6], atol=1e-15) and not dx.any() and not ddx.any()
    assert np.linalg.norm(p(12.0)[1]) == pytest.approx(p.cruise_speed)
    assert p.breakpoints == (0.0, 5.0, 20.0, 25.0)


def test_position_velocity_acceleration_are_consistent() -> None:
    """Numerical derivatives of x_d and dx_d match dx_d and ddx_d away from breakpoints."""
    p = paper_path()
    h = 1e-5
    for t in np.linspace(0.1, 24.9, 97):
        if min(abs(t - b) for b in p.breakpoints) < 1e-3:
            continue
        assert np.allclose((p(t + h)[0] - p(t - h)[0]) / (2 * h), p(t)[1], atol=1e-9)
        assert np.allclose((p(t + h)[1] - p(t - h)[1]) / (2 * h), p(t)[2], atol=1e-7)
    # continuity of position and velocity at the breakpoints
    for b in p.breakpoints:
        assert np.allclose(p(b - 1e-9)[0], p(b)[0], atol=1e-9)
        assert np.allclose(p(b - 1e-9)[1], p(b)[1], atol=1e-9)


def test_forced_phase_selects_the_segment_piece() -> None:
    p = paper_path()
    assert np.linalg.norm(p(5.0)[2]) == 0.0  # right-continuous by default
    assert np.linalg.norm(p(5.0, phase=1)[2]) == pytest.approx(p.acceleration)


def test_rejects_infeasible_profiles() -> None:
    with pytest.raises(ValueError, match="path.v_max"):
        paper_path(v_max=0.03)
    with pytest.raises(ValueError, match="path.t_c"):
        paper_path(t_c=13.0)
    with pytest.raises(ValueError, match="path.t_f"):
        paper_path(t_f=-1.0)
    with pytest.raises(ValueError, match="path.x_end"):
        paper_path(x_end=(0.2, 0.2))  # type: ignore[arg-type]

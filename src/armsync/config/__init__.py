"""Configuration: a scenario file becomes validated, frozen data; nothing here runs a law.

:mod:`armsync.config.scenario` holds the :class:`Scenario` and its tables (re-exported
here), :mod:`armsync.config.files` reads and writes scenario files and the built-ins, and
the other modules hold one table each: the leader (simulated or recorded), the link,
the workspace mapping, the follower's control, arms with different joint counts, the
hardware, and the scenario of ``armsync teleop``.
"""

from armsync.config.scenario import (
    FOLLOWER_LAWS,
    MAX_SAMPLES,
    PATH_CHECK_POINTS,
    SAMPLE_GRID_TOL,
    SOURCES,
    SYMMETRY_RTOL,
    Backend,
    FollowerGains,
    FollowerLaw,
    FrictionModel,
    InitialState,
    LeaderGains,
    Mode,
    Scenario,
    SimSettings,
    VirtualGains,
    gain_matrix,
)

__all__ = ["FOLLOWER_LAWS", "MAX_SAMPLES", "PATH_CHECK_POINTS", "SAMPLE_GRID_TOL", "SOURCES",
           "SYMMETRY_RTOL", "Backend", "FollowerGains", "FollowerLaw", "FrictionModel",
           "InitialState", "LeaderGains", "Mode", "Scenario", "SimSettings", "VirtualGains",
           "gain_matrix"]

"""Engines of the closed loop behind one interface (see :mod:`armsync.engines.run`)."""

"""Live use: :class:`~armsync.live.controller.SyncController` in a real-time loop (issue 15).

:mod:`armsync.live.udp` streams a leader's measured joint positions as UDP datagrams and
runs the controller in a fixed-rate loop fed by them, with a simulated follower;
:mod:`armsync.live.sender` is the leader's side alone; :mod:`armsync.live.guard` the
receiver's peer rule (one peer, a sequence window, plausible positions, a bound per tick,
an optional shared key: issue 29); :mod:`armsync.live.options` the command's options;
:mod:`armsync.live.stats` sums up what the loop recorded (period, step time, sample age).
docs/embedding.md, section "A 1 kHz loop fed over UDP", shows both ends.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

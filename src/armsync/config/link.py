"""The link from the leader side to the follower side (scenario table ``[link]``).

A network between the arms: the leader side sends its measured joint positions (after
its own encoder model, ``[sensors]``) in packets; each packet is late by ``delay_s``
plus a random ``jitter_s`` share, or lost. The follower side keeps the newest sample
received (by its stamp), so a late packet never takes it back in time. The link acts on
the leader's samples only; the follower's own encoders are untouched. The law is
:func:`armsync.hardware.link.link_step`, run by the realistic engine.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from armsync.config.hardware import nonneg


@dataclass(frozen=True)
class LinkSettings:
    """A leader -> follower link: latency, jitter, loss, packet rate.

    Parameters
    ----------
    delay_s : float
        Constant one-way latency of every packet [s].
    jitter_s : float
        Extra latency of each packet, uniform in ``[0, jitter_s]`` [s]; packets may
        arrive out of order.
    loss_probability : float
        Probability that a packet is lost (independently); the follower side holds its
        last received sample, and the watchdog (``safety.leader_timeout_s``) sees the gap.
    rate_hz : float
        Packet rate; the controller rate divided by an integer; 0 means the controller
        rate (one packet per controller tick).
    seed : int or None
        Seed of the link's random stream (loss, jitter); ``None`` means ``sensors.seed``
        plus one.
    """

    delay_s: float = 0.0
    jitter_s: float = 0.0
    loss_probability: float = 0.0
    rate_hz: float = 0.0
    seed: int | None = None

    def __post_init__(self) -> None:
        for name in ("delay_s", "jitter_s", "loss_probability", "rate_hz"):
            nonneg(getattr(self, name), f"link.{name}")
        if self.loss_probability >= 1.0:
            raise ValueError("link.loss_probability: must be < 1")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int)
                                      or self.seed < 0):
            raise ValueError(f"link.seed: expected an integer >= 0, got {self.seed!r}")

    @property
    def ideal(self) -> bool:
        """No effect: every leader sample reaches the follower side at once.

        A packet rate other than the controller's is not ideal (``rate_hz`` > 0).
        """
        return (self.delay_s == 0 and self.jitter_s == 0 and self.loss_probability == 0
                and self.rate_hz == 0)

    @property
    def random(self) -> bool:
        """Whether the link draws from its random stream (jitter or loss)."""
        return self.jitter_s > 0 or self.loss_probability > 0

    def seed_for(self, sensor_seed: int) -> int:
        """The seed of the link's stream: ``seed``, or ``sensor_seed + 1``."""
        return sensor_seed + 1 if self.seed is None else self.seed


def check_link(sc: Any) -> None:
    """What a non-ideal link needs of the rest of the scenario (nothing if ideal).

    ``sc`` is the :class:`armsync.config.Scenario` being built (not imported).
    """
    link = sc.link
    if not isinstance(link, LinkSettings):
        raise ValueError("link: expected a LinkSettings")
    if link.ideal:
        return
    if sc.simulation.mode == "continuous":
        raise ValueError("simulation.mode: a [link] is sampled data; it needs mode = 'sampled'")
    fc = sc.simulation.sample_rate_hz
    rate = link.rate_hz or fc
    every = fc / rate
    if every < 1.0 - 1e-9 or abs(every - round(every)) > 1e-9 * every:
        raise ValueError(f"link.rate_hz: {rate} Hz must be the controller rate {fc} Hz "
                         f"divided by an integer")

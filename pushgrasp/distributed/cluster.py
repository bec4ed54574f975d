"""Joining Ray: ``ray.address`` = ``local`` (this machine), ``auto`` or ``host:port``.

``connect`` reuses a Ray instance the caller already started (a test's ``ray.init(num_cpus=2)``,
a notebook's) and says whether it started one itself, so that only that one is shut down.

A ``host:port`` address is first probed with a TCP connection, retried until
``ray.connect_timeout``: ``ray.init`` itself has no deadline for a head that does not answer (Ray
2.61 here was still retrying its GCS connection after 200 s), so an unreachable head gets one
line after the configured time instead.
"""

from __future__ import annotations

import socket
import sys
import time

from pushgrasp.distributed import require_ray
from pushgrasp.distributed.config import RayConfig


def connect(cfg: RayConfig, what: str) -> bool:
    """Connect to the Ray of ``cfg``; True if this call started it (shut it down after)."""
    ray = require_ray(what)
    cfg.validate()
    if ray.is_initialized():
        return False
    if cfg.address == "local":
        start_local(cfg.num_cpus)
    else:
        if cfg.address != "auto":
            wait_for_head(cfg.address, cfg.connect_timeout)
        try:
            ray.init(address=cfg.address, logging_level="warning")
        except ConnectionError as exc:
            raise ValueError(f"ray.address={cfg.address!r}: no Ray cluster there ({exc}); start "
                             "one with `ray start --head` or use ray.address=local") from None
    return True


def wait_for_head(address: str, timeout: float) -> None:
    """Return once ``host:port`` (``ray://`` allowed) accepts a TCP connection; a ``ValueError``
    naming the address and ``ray.connect_timeout`` if it does not within ``timeout`` s."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    host = host.strip("[]")
    deadline = time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((host, int(port)), timeout=min(timeout, 2.0)):
                return
        except OSError as exc:
            if time.monotonic() >= deadline:
                raise ValueError(f"ray.address={address!r}: no Ray head answered within "
                                 f"ray.connect_timeout={timeout:g} s ({exc.strerror or exc}); "
                                 f"start one there with `ray start --head --port={port}`, "
                                 f"check the address and the firewall, or use "
                                 f"ray.address=local") from None
        time.sleep(min(0.2, max(deadline - time.monotonic(), 0.0)))


def start_local(num_cpus: int | None = None) -> None:
    """``ray.init()`` on this machine (no dashboard). Ray waits a fixed 30 s for its own
    processes to start; on a heavily loaded machine it can fail with "timed out during
    startup": run again when the machine is less busy."""
    import ray

    # ray's own default (ray_constants.LOGGER_LEVEL) is a level name, as here; its annotation
    # says int
    ray.init(num_cpus=num_cpus, include_dashboard=False,
             logging_level="warning")  # pyright: ignore[reportArgumentType]


def kill_actors(handles: list) -> None:
    """Kill every Ray actor of ``handles``; one already gone is skipped."""
    import ray

    for h in handles:
        try:
            ray.kill(h)
        except Exception:  # already gone
            pass


def disconnect(started: bool) -> None:
    """Shut Ray down if :func:`connect` started it."""
    if started:
        import ray

        ray.shutdown()


def check_capacity(cfg: RayConfig, actors: int, key: str = "trainer.actors") -> None:
    """A local Ray that cannot place ``actors`` actors would wait forever: say so at start-up.
    ``key`` is the config key that asked for them (``trainer.actors``, ``workers``)."""
    import ray

    total = float(ray.cluster_resources().get("CPU", 0.0))
    need = actors * cfg.cpus_per_actor
    if need <= total:
        return
    msg = (f"{key}={actors} x ray.cpus_per_actor={cfg.cpus_per_actor} needs {need:g} "
           f"CPUs but the Ray cluster has {total:g}")
    if cfg.address == "local":
        raise ValueError(f"{msg}; lower {key} or ray.cpus_per_actor (e.g. 0.5 to run two per "
                         "core)")
    print(f"[ray] {msg}: the rest wait until the cluster grows", file=sys.stderr)

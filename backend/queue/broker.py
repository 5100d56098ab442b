"""The Dramatiq broker and the one actor: ``axiswatch_process_job(job_id)``.

Dramatiq rather than Celery: it acknowledges a message only after the actor returns (Celery
acknowledges on receipt unless ``acks_late``), its Redis broker re-queues the unacknowledged
messages of a worker whose heartbeat stops (Celery on Redis waits for a visibility timeout,
an hour by default), and a worker embeds in our own ``axiswatch worker`` process in a few
lines. Redis (``redis://``) and RabbitMQ (``amqp://``) are both supported.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import dramatiq
from dramatiq.brokers.rabbitmq import RabbitmqBroker
from dramatiq.brokers.redis import RedisBroker
from dramatiq.middleware import AgeLimit, Callbacks, Pipelines, Retries, ShutdownNotifications

QUEUE_NAME = "axiswatch"
ACTOR_NAME = "axiswatch_process_job"
# A calibration on a long trace can take many minutes; the row, not the broker, tracks it.
TIME_LIMIT_MS = 6 * 3600 * 1000
# Retries are for infrastructure failures only (a handler's own error fails the job row).
MAX_RETRIES = 10
# A worker silent this long is taken as dead and its unacknowledged messages re-delivered.
HEARTBEAT_TIMEOUT_MS = 15_000


def make_broker(url: str, namespace: str = "axiswatch") -> dramatiq.Broker:
    """A broker for ``redis://`` or ``amqp://`` (``amqps://``) ``url``.

    ``namespace`` prefixes the Redis keys (two installs may share one Redis); on RabbitMQ
    give each install its own vhost in the URL instead.
    """
    middleware = [AgeLimit(), ShutdownNotifications(), Callbacks(), Pipelines(), Retries()]
    if url.startswith(("redis://", "rediss://", "unix://")):
        return RedisBroker(
            url=url,
            middleware=middleware,
            namespace=namespace,
            heartbeat_timeout=HEARTBEAT_TIMEOUT_MS,
        )
    if url.startswith(("amqp://", "amqps://")):
        return RabbitmqBroker(url=url, middleware=middleware)
    raise ValueError(f"AXISWATCH_QUEUE_URL must be redis://... or amqp://..., not {url!r}")


def make_actor(broker: dramatiq.Broker, fn: Callable[[int], Any]) -> dramatiq.Actor[Any, Any]:
    """Register the job actor on ``broker`` (``fn`` runs in workers; senders pass a stub)."""
    return dramatiq.Actor(
        fn,
        broker=broker,
        actor_name=ACTOR_NAME,
        queue_name=QUEUE_NAME,
        priority=0,
        options={"max_retries": MAX_RETRIES, "time_limit": TIME_LIMIT_MS},
    )


def ping(broker: dramatiq.Broker) -> None:
    """Raise unless the broker answers (readiness)."""
    if isinstance(broker, RedisBroker):
        broker.client.ping()
    elif isinstance(broker, RabbitmqBroker):
        if not broker.connection.is_open:  # opens one (per thread) if there is none
            raise ConnectionError("RabbitMQ connection is closed")
    else:  # pragma: no cover - only the two brokers above are built
        raise TypeError(type(broker).__name__)


def queue_depth(broker: dramatiq.Broker) -> int | None:
    """Messages waiting in the broker (None when the broker cannot say cheaply)."""
    if isinstance(broker, RedisBroker):
        return int(broker.client.llen(f"{broker.namespace}:{QUEUE_NAME}"))
    return None

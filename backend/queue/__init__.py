"""Processing through a message queue (Dramatiq on Redis or RabbitMQ), for plant deployments.

The ``jobs`` row stays the truth; a message only says "job N may be ready". A worker claims
the row (conditional update, ``FOR UPDATE SKIP LOCKED``) while holding a PostgreSQL
session-level advisory lock on the job id for as long as it runs it. The lock dies with the
worker's connection, so a ``processing`` row whose lock can be taken belongs to a lost worker
and is queued again (:func:`backend.queue.leases.reap`). Duplicate messages are harmless: a
row that is no longer ``queued`` is not claimed twice.
"""

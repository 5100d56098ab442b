"""Processing off the request path: durable job rows and the in-process runner."""

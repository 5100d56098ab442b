"""Storage: the upload spool and the database writes that make an upload durable."""

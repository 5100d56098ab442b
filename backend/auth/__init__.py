"""Authentication and roles: users (Argon2id), browser sessions, machine API tokens."""

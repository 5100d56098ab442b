"""Tests of the API as a whole (its OpenAPI document), beside the per-route tests."""

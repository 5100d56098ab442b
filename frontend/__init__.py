"""The dashboard's static assets (HTML, CSS, ES modules), shipped as package data."""

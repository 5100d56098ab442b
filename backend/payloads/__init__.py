"""The stored results and API answers, one pydantic model each, one module per result family.

A service that stores a result (:mod:`backend.storage.results`) builds its model here and
stores ``model.model_dump(mode="json")``; the route that serves it names the same model as
its ``response_model``. The stored JSON, the API and ``/docs`` are then one schema.

- :mod:`~backend.payloads.ae`: AE capture metadata, per-record AE features (``ae_capture``,
  ``ae_features``) and the AE views (waveform, spectrum, nut position);
- :mod:`~backend.payloads.comparison`: measured vs model (``comparison``);
- :mod:`~backend.payloads.health`: load factor per record (``health``), axis health views;
- :mod:`~backend.payloads.life`: a trace's duty (``duty``), fatigue life, wear forecast;
- :mod:`~backend.payloads.alarms`: alarms, rules, sensor state, residual limits.

Pydantic lives in the backend only: sim_core's results stay plain (``AEFeatures``,
``Comparison``), the models here are what the backend makes of them.
"""

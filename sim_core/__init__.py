"""AxisWatch science core: drive models and acoustic-emission features.

Importable without the web stack (numpy, scipy, numba only).
"""

__all__: list[str] = []

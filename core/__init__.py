"""The project's shared vocabulary: types, enums, rotations, errors, resources.

``core`` imports nothing of the project (numpy, numba and pydantic only); ``links``,
``sitl_plant``, ``fnn`` and ``gcs`` all import from it.  See docs/ARCHITECTURE.md.
"""

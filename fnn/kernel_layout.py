"""The buffers of the fuzzy-neural controller's compiled step (``fnn.kernels._fused_step``),
without numba: ``fnn.hierarchy`` packs and reads them with these names, the kernel (numba's JIT,
or the same code compiled ahead of time, ``fnn.native``) with the same constants."""

from __future__ import annotations

#: ``_fused_step``'s input vector: position 3, velocity 3, reference velocity 3, has-position,
#: reference position 3, has-acceleration, reference acceleration 3, yaw, quaternion 4, rates 3
IN_SIZE = 25
#: its status (``out[4]``): volts in out[0:4]; an attitude target (quaternion out[6:10]); the
#: allocation left [0, F_max] (``FnnHierarchy._motors`` desaturates in Python)
ST_VOLTS, ST_ATTITUDE, ST_DESATURATE = 0.0, 1.0, 2.0

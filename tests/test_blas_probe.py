"""``sitl_plant.blas_probe``: numba's BLAS probe is served without importing ``scipy.linalg``
(and, through it, ``numpy.f2py``), and ``scipy.linalg`` and numba's BLAS calls still work
afterwards.  Each check runs in a fresh interpreter: the probe acts once per process."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def _run(code: str) -> str:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip()


def test_that_a_plant_kernel_call_imports_neither_scipy_linalg_nor_f2py():
    out = _run("""
        import sys
        import numpy as np
        from core.vehicle import load_vehicle
        from sitl_plant import kernels
        p = kernels.pack_params(load_vehicle())
        x = np.zeros((1, kernels.FULL_SIZE)); x[0, 6] = 1.0
        kernels.step_batch(x, np.zeros((1, 4)), np.zeros((1, 3)), p[None, :].copy(), 1e-3, 1,
                           True)
        assert "scipy.linalg.cython_blas" in sys.modules
        print("scipy.linalg" in sys.modules, "numpy.f2py" in sys.modules)
    """)
    assert out == "False False"


def test_that_scipy_linalg_and_numba_blas_work_after_the_probe():
    out = _run("""
        import numpy as np
        from numba import njit
        import sitl_plant.kernels  # noqa: F401  (the probe)
        import scipy.linalg
        import scipy.linalg.cython_blas as cb

        @njit
        def mv(a, b):
            return np.dot(a, b)

        assert scipy.linalg.cython_blas is cb
        assert np.allclose(scipy.linalg.expm(np.zeros((2, 2))), np.eye(2))
        print(mv(np.eye(3) * 2.0, np.ones(3)).tolist())
    """)
    assert out == "[2.0, 2.0, 2.0]"

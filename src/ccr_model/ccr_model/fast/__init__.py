"""The compiled kernels (numba) of the model, one module per algorithm as in the package above:
se3 (the group operations the kinematics need), kinematics (a body's Magnus pass and the packed
chain's), dynamics (the per-body terms and regressor, their assembly, M and f to accelerations),
constraints, tendons, linalg (Cholesky over envelopes, substitutions, the Gram product, the
projector and the KKT solves), integrators and plant (the plant's accelerations and step under
tensions or a held generalized force).

The packed kernels read a chain's data as padded arrays (packed.PackedChain, ClosedChain.pack()).
Each kernel computes what its plain-numpy counterpart computes (ccr_model's se3.py,
kinematics.py, backend_reference.py and the algorithm modules), which stay the test oracle; the
linear algebra, the integrators' formulas and the plant's step exist only here. Compilation is
cached on disk (`make setup` fills the cache), so no node compiles at run time.
"""

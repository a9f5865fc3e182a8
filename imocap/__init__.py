"""imocap: sparse inertial motion capture as services on a Zenoh bus.

Subpackages: ``core`` (pure numpy/scipy algorithms), ``bus`` (Zenoh keys, codec, sessions),
``runtime`` (onnxruntime model loading), ``train`` (torch, optional extra), ``viz`` (plots),
``bench`` (the ``imocap bench`` benchmarks), ``cli`` (the ``imocap`` command). The services are in
the ``services`` package beside it. See docs/conventions.md for frames, units and quaternion order.
"""

__version__ = "0.1.0"

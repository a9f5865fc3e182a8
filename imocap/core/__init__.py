"""Pure numpy/scipy core shared by every service and offline tool.

Nothing here imports zenoh, onnxruntime or torch (tests/design/test_import_rules.py enforces it).
"""

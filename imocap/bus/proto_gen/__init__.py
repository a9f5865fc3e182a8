"""Generated protobuf code (proto/generate.py); do not edit by hand."""

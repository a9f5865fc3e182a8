"""The Zenoh layer: configuration, key expressions (docs/keys.md), protobuf codec, lossless pub/sub, sessions and
the lifecycle every service shares. The measured Zenoh facts it relies on: docs/bus-notes.md.
"""

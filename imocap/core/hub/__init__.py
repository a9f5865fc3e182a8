"""The sensor hub: byte protocol (:mod:`.protocol`, proto/hub_protocol.md), frame encoder and streaming decoder,
BLE packets, datasheet scaling (:mod:`.parts`), sequence and clock timeline, fault injection, virtual hub.
"""

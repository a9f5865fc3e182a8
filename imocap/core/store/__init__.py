"""Recordings as MCAP files: writing with bounded loss, recovering truncated files, reading, exporting.

Bus-free: schemas come in as :class:`~imocap.core.store.mcap_file.SchemaSpec` (name + serialized
FileDescriptorSet), messages as bytes; the store service (services/store) adapts them to the bus.
"""

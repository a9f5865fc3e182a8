"""The ingest service: hub bytes (serial/USB, socket, pty, BLE) → raw samples on the bus."""

"""The fusion service: raw samples → orientation per sensor, batched over sensors, sharded, resumable."""

"""Security of a deployment: development certificates (``certs``), access-control rules (``acl``) and the
TLS settings of the bus (``tls``). Zenoh's own TLS, mutual TLS and access control do the work (docs/security.md)."""

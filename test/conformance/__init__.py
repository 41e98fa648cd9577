"""The protocol conformance suite: docs/protocol.md against a device, on the wire only."""

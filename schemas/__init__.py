"""Every message type, its JSON Schema, and the registry of key expressions."""

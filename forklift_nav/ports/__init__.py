"""Serial ports: the link the device sessions talk through, and pseudo-terminals for emulators."""

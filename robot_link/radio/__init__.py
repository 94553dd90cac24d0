"""The radio link to a real robot: XBee API frames, transparent-mode framing, the payloads."""

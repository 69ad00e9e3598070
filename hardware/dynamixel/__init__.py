"""The ``dynamixel`` backend: five X-series servos on one Protocol 2.0 bus, and an emulator of
such a bus behind a pseudo-terminal for running the unmodified SDK without hardware."""

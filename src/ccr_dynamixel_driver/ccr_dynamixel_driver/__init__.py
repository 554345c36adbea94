"""Dynamixel AX-12A (Protocol 1.0) tendon-servo driver and bus emulator."""

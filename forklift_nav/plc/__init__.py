"""The PLC that runs the 100 Hz drive loops: the PC-PLC protocol, the PC's rules, an emulator."""

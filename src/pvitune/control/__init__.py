"""Pure control math: filters, phase variable, calibrations, impedance, volitional decoder, controller.

Nothing here does I/O or imports the network, the simulator or the UI, so the same code runs on the Pi, in the
virtual patient and in offline analysis.
"""

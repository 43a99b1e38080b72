"""The one error type of every calibration: a sentence a clinician can act on."""


class CalibrationError(ValueError):
    """A calibration was refused; the message says why and what to do."""

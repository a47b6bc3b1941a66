"""Control: open-loop fin commands, the MFAC recurrence, PID, reference speed signals, and the
closed-loop controllers as init / step objects (``closed_loop``)."""
from . import closed_loop, references
from .mfac import MFACParams, MFACState, decode_ch6, decode_ch7, mfac_control, mfac_init, mfac_step
from .pid import PIDParams, PIDState, pid_control, pid_init, pid_step
from .signals import Matsuoka, PWRSquareWave, Sinusoid

__all__ = [
    "Matsuoka", "PWRSquareWave", "Sinusoid", "MFACParams", "MFACState", "mfac_init", "mfac_step", "mfac_control",
    "decode_ch6", "decode_ch7", "PIDParams", "PIDState", "pid_init", "pid_step", "pid_control", "references",
    "closed_loop",
]

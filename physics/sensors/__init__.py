"""The sensors: the wrist F/T at the flange and the FSR in the sponge (the label).

Public API (contract fixed by the lead):

* :func:`wrist_ft` — the HEX-E reading (N, 6) in the flange frame;
* :func:`true_tip_wrench_at_flange` — the contact wrench on the robot at the flange, in S;
* :func:`fsr_adc` — the FSR's ADC counts (N,).
"""

from physics.sensors.fsr import FsrParams, fsr_adc
from physics.sensors.ft import true_tip_wrench_at_flange, wrist_ft

__all__ = ["FsrParams", "fsr_adc", "true_tip_wrench_at_flange", "wrist_ft"]

"""The contract every layer reads: signal schemas, the trial format and the dataset layout.

Small and below everything else (numpy, pandas and pyarrow only), so that reading a trial
never imports the simulator::

    from signals import SignalSchema, Channel, SWAB, Trial, read_trial, write_trial
    from signals.dataset import Dataset
"""

from __future__ import annotations

from signals.errors import TipforceError, retryable
from signals.schema import Channel, SchemaError, SignalSchema, format_key, parse_key
from signals.swab import SWAB
from signals.trial import Trial, TrialFormatError, read_trial, write_trial

__all__ = ["SWAB", "Channel", "SchemaError", "SignalSchema", "TipforceError", "Trial",
           "TrialFormatError", "format_key", "parse_key", "read_trial", "retryable",
           "write_trial"]

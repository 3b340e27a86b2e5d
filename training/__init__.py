"""PyTorch training of the tip-force estimators and the paper's Tables I–III.

Modules: ``data`` (trials → normalised arrays, splits, feature masks, windows),
``models`` (five architectures by name), ``formulations`` + ``trainer`` (efficient
training: TBPTT streams for the LSTM, whole causal chunks for CNN/TCN, windows for
MLP/Transformer), ``checkpoint``, ``metrics``, ``latency``, ``reproduce`` + ``report`` +
``figures`` (`tipforce reproduce`), ``cli``. FiLM, adaptation and ONNX export live in
``film``, ``adapt``, ``export`` (their own engineer's modules).
"""

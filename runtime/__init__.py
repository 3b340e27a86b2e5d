"""What serving needs and training shares, without torch: the artifact set, the ONNX Runtime
wrapper, the numpy FiLM head, z-only adaptation, context selection and conformal intervals.

Layers: ``physics`` ← ``runtime`` ← ``training``; ``app`` and ``registry`` use ``runtime`` and
never ``training`` at import time (``docs/architecture.md``; enforced by import-linter).
"""

"""Streaming inference over WebSocket: protocol, pooled state, batched engine, route.

All live stateful streams of a model version are stepped together, one ONNX Runtime
call per tick; see ``engine`` for the strategy and ``protocol`` for the messages.
"""

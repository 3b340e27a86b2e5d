"""Torch-free serving: artifact sets from the registry, loaded models, inference."""

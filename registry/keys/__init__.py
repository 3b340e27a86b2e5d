"""API keys: random tokens stored as sha256 hashes, with scopes, revocable."""

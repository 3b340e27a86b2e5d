"""Model versions, their artifacts and metadata, and aliases with their history."""
